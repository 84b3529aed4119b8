# syntax=docker/dockerfile:1
# The grasp-planner service image: `grasp-planner serve` on port 8000, storage in /data.
# Build: docker build -t grasp-planner .   Run: docker run -p 8000:8000 -v gp-data:/data grasp-planner
# One server process per core: docker run ... grasp-planner serve --host 0.0.0.0 --port 8000 --processes 2
# YCB meshes into the volume (once; the planner's cache is /data/cache):
#   docker run --rm -v gp-data:/data grasp-planner meshes fetch ycb
# Reproducible: every dependency is pinned by docs/requirements.lock (the versions a clean
# `pip install .` resolved for Python 3.11 on linux x86_64; regenerate it the same way).
FROM python:3.11-slim AS build
WORKDIR /src
COPY docs/requirements.lock ./
COPY pyproject.toml README.md ./
COPY planner ./planner
COPY tasks_library ./tasks_library
COPY api ./api
COPY meshes ./meshes
RUN pip wheel --no-cache-dir --wheel-dir /wheels --constraint requirements.lock .

FROM python:3.11-slim
RUN useradd --create-home --uid 1000 planner && mkdir /data && chown planner /data
# the wheels are mounted for this step only: they never become a layer of the image
RUN --mount=type=bind,from=build,source=/wheels,target=/wheels \
    pip install --no-cache-dir --no-index --find-links /wheels grasp-planner
USER planner
WORKDIR /home/planner
ENV MPLBACKEND=Agg GRASP_PLANNER_STORAGE_DIR=/data GRASP_PLANNER_CACHE=/data/cache
VOLUME /data
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s \
  CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4)"
ENTRYPOINT ["grasp-planner"]
CMD ["serve", "--host", "0.0.0.0", "--port", "8000"]
