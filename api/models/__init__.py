"""Request and response models (pydantic v2). The planner validates the content again and
names the field in its errors; these models give the OpenAPI document its typed schemas.

One module per concept, imported from where they live (this package re-exports nothing):

- :mod:`api.models.common`: the problem details of every error and the vector and matrix types;
- :mod:`api.models.options`: the plan and job options models built from the option table, and
  the service's own maxima;
- :mod:`api.models.inline`: inline meshes, hands and tasks, and the reference-or-inline choice
  of each;
- :mod:`api.models.evaluations`: ``POST /v1/evaluations``, its contacts and postures;
- :mod:`api.models.resources`: stored meshes, tasks and hands;
- :mod:`api.models.plans`: a plan's request, its record, progress and status;
- :mod:`api.models.jobs`: a batch manifest and its job's records;
- :mod:`api.models.exports`: the ROS and MoveIt messages of a plan's grasp.
"""
