"""The image is reproducible and lean (Dockerfile), and its lock file pins every dependency
pyproject.toml declares with a version that satisfies the declaration. (No Docker engine runs
the build here; these are the properties the build relies on.)"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

ROOT = Path(__file__).resolve().parents[1]
DOCKERFILE = (ROOT / "Dockerfile").read_text()


def pins() -> dict[str, str]:
    lines = (ROOT / "docs/requirements.lock").read_text().splitlines()
    out = {}
    for line in lines:
        if line.strip() and not line.startswith("#"):
            name, _, version = line.partition("==")
            assert version, f"not pinned: {line!r}"
            out[canonicalize_name(name)] = version
    return out


def test_the_lock_pins_every_declared_dependency_within_its_range():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    locked = pins()
    for spec in project["dependencies"]:
        requirement = Requirement(spec)
        name = canonicalize_name(requirement.name)
        assert name in locked, f"{name} is declared but not in docs/requirements.lock"
        assert requirement.specifier.contains(locked[name]), (spec, locked[name])


def test_the_wheels_never_become_a_layer_and_the_build_uses_the_lock():
    stages = re.split(r"^FROM ", DOCKERFILE, flags=re.M)[1:]
    assert len(stages) == 2
    build, final = stages
    assert "--constraint requirements.lock" in build and "COPY docs/requirements.lock" in build
    instructions = re.sub(r"\s*\\\n\s*", " ", final).splitlines()  # continuation lines joined
    uses = [line for line in instructions if "/wheels" in line]
    assert uses == [
        "RUN --mount=type=bind,from=build,source=/wheels,target=/wheels "
        "pip install --no-cache-dir --no-index --find-links /wheels grasp-planner"
    ]
    assert not re.search(r"^COPY --from=build", final, flags=re.M)


def test_every_copied_source_exists():
    for line in re.findall(r"^COPY (?!--)(.+)$", DOCKERFILE, flags=re.M):
        *sources, _ = line.split()
        for source in sources:
            assert (ROOT / source).exists(), source
