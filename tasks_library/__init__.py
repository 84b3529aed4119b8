"""The task library: one YAML file per task; the schema is in README.md."""
