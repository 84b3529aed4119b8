# The grasp-planner image. Until the HTTP service exists (issue 6) its default command is
# the command-line tool's main job, the Figure 11 reproduction.
FROM python:3.11-slim AS build
WORKDIR /src
COPY pyproject.toml README.md ./
COPY planner ./planner
COPY tasks_library ./tasks_library
COPY api ./api
COPY meshes ./meshes
RUN pip wheel --no-cache-dir --wheel-dir /wheels .

FROM python:3.11-slim
RUN useradd --create-home --uid 1000 planner
COPY --from=build /wheels /wheels
RUN pip install --no-cache-dir /wheels/*.whl && rm -rf /wheels
USER planner
WORKDIR /home/planner
ENV MPLBACKEND=Agg
HEALTHCHECK CMD grasp-planner tasks list > /dev/null || exit 1
ENTRYPOINT ["grasp-planner"]
CMD ["reproduce", "figure-11"]
