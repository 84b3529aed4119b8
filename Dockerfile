# The grasp-planner service image: `grasp-planner serve` on port 8000, storage in /data.
# Build: docker build -t grasp-planner .   Run: docker run -p 8000:8000 -v gp-data:/data grasp-planner
# One server process per core: docker run ... grasp-planner serve --host 0.0.0.0 --port 8000 --processes 2
FROM python:3.11-slim AS build
WORKDIR /src
COPY pyproject.toml README.md ./
COPY planner ./planner
COPY tasks_library ./tasks_library
COPY api ./api
COPY meshes ./meshes
RUN pip wheel --no-cache-dir --wheel-dir /wheels .

FROM python:3.11-slim
RUN useradd --create-home --uid 1000 planner && mkdir /data && chown planner /data
COPY --from=build /wheels /wheels
RUN pip install --no-cache-dir /wheels/*.whl && rm -rf /wheels
USER planner
WORKDIR /home/planner
ENV MPLBACKEND=Agg GRASP_PLANNER_STORAGE_DIR=/data GRASP_PLANNER_CACHE=/data/cache
VOLUME /data
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s \
  CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4)"
ENTRYPOINT ["grasp-planner"]
CMD ["serve", "--host", "0.0.0.0", "--port", "8000"]
