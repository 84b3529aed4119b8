"""Hand uploads through FastAPI's TestClient: descriptions (JSON body, YAML/JSON file), URDF
and MJCF models in .zip/.tar.gz archives, and every refused upload (unsafe archive members,
limits, parser errors) as problem+json naming the problem."""

from __future__ import annotations

import io
import json
import stat
import tarfile
import zipfile
from pathlib import Path

import pytest
import yaml

pytest.importorskip("fastapi")
pytest.importorskip("httpx")

from planner.hands.catalogue import hand_names
from planner.hands.description import builtin_hands, load_hand
from planner.hands.description_writer import hand_summary
from planner.hands.mjcf import hand_from_mjcf
from planner.hands.urdf import hand_from_urdf
from tests.test_api import assert_problem, close, make_client
from tests.test_hand_import import TOY_MJCF, TOY_URDF

ROOT = Path(__file__).resolve().parents[1]
PLANAR_YAML = (ROOT / "planner/hands/builtin/planar-two-finger.yaml").read_bytes()
PLANAR = yaml.safe_load(PLANAR_YAML)
URDF_FIELDS = {"model": "toy/toy.urdf", "palm": "palm", "tips": ["a_tip", "b_tip"]}
MESH_URDF = """<?xml version="1.0"?>
<robot name="meshy">
  <link name="palm"><visual><geometry><mesh filename="{mesh}"/></geometry></visual></link>
  <link name="tip"/>
  <joint name="j" type="revolute"><parent link="palm"/><child link="tip"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


@pytest.fixture
def client(tmp_path):
    with make_client(tmp_path) as c:
        yield c


def json_of(value):
    return json.loads(json.dumps(value))


def zip_of(members: dict[str, str | bytes], modes: dict[str, int] | None = None) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            info = zipfile.ZipInfo(name)
            info.compress_type = zipfile.ZIP_DEFLATED
            if modes and name in modes:
                info.external_attr = modes[name] << 16
            archive.writestr(info, data)
    return buffer.getvalue()


def tgz_of(members: dict[str, str | bytes], special: list[tarfile.TarInfo] = ()) -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as archive:
        for name, data in members.items():
            data = data.encode() if isinstance(data, str) else data
            info = tarfile.TarInfo(name)
            info.size = len(data)
            archive.addfile(info, io.BytesIO(data))
        for info in special:
            archive.addfile(info)
    return buffer.getvalue()


def tar_info(name: str, kind: bytes, **fields) -> tarfile.TarInfo:
    info = tarfile.TarInfo(name)
    info.type = kind
    for key, value in fields.items():
        setattr(info, key, value)
    return info


def upload(client, content: bytes, filename: str = "toy.zip", **fields):
    data = {**URDF_FIELDS, "tip_radius": "0.008", **fields}
    return client.post("/v1/hands/archives", files={"archive": (filename, content)}, data=data)


def staging_dirs(tmp_path: Path) -> list[Path]:
    return list((tmp_path / "store" / "hands").glob(".upload-*"))


# built-in hands and descriptions --------------------------------------------------------------


def test_builtin_hands_are_listed_and_read(client):
    listed = client.get("/v1/hands").json()["hands"]
    builtin = [h for h in listed if h["origin"] == "builtin"]
    n = len(builtin_hands())
    assert [h["id"] for h in builtin] == builtin_hands() == [h["id"] for h in listed[:n]]
    assert {h["origin"] for h in listed} == {"builtin", "vendor"}  # tests/test_vendor_names.py
    for name in builtin_hands():
        response = client.get(f"/v1/hands/{name}")
        assert response.status_code == 200
        assert close(response.json(), json_of(hand_summary(load_hand(name))))


def test_description_body_upload_and_read_back(client):
    response = client.post("/v1/hands", json=PLANAR | {"name": "my-pinch"})
    assert response.status_code == 201, response.text
    record = response.json()
    assert len(record["id"]) == 64 and record["format"] == "description"
    assert record["origin"] == "uploaded" and record["parameters"] == {}
    expected = json_of(hand_summary(load_hand("planar-two-finger"))) | {"name": "my-pinch"}
    assert close(record["summary"], expected)
    assert close(client.get(f"/v1/hands/{record['id']}").json(), expected)
    listed = client.get("/v1/hands").json()["hands"]
    assert listed[-1] == {
        "id": record["id"],
        "origin": "uploaded",
        "format": "description",
        "name": "my-pinch",
        "dof": 4,
    }
    again = client.post("/v1/hands", json=PLANAR | {"name": "my-pinch"})
    assert again.status_code == 200 and again.json()["id"] == record["id"]


@pytest.mark.parametrize(
    ("filename", "content"),
    [("pinch.yaml", PLANAR_YAML), ("pinch.yml", PLANAR_YAML), ("pinch.json", json.dumps(PLANAR))],
)
def test_description_file_upload(client, filename, content):
    response = client.post("/v1/hands/descriptions", files={"file": (filename, content)})
    assert response.status_code == 201, response.text
    record = response.json()
    assert record["filename"] == filename and record["size"] == len(content)
    expected = json_of(hand_summary(load_hand("planar-two-finger")))
    assert close(client.get(f"/v1/hands/{record['id']}").json(), expected)
    # the same hand as a JSON body is the same stored hand
    assert client.post("/v1/hands", json=PLANAR).json()["id"] == record["id"]


def test_uploaded_hands_survive_a_new_app(tmp_path):
    with make_client(tmp_path) as c:
        described = c.post("/v1/hands", json=PLANAR).json()
        imported = upload(c, zip_of({"toy/toy.urdf": TOY_URDF})).json()
    with make_client(tmp_path) as c:
        for record in (described, imported):
            response = c.get(f"/v1/hands/{record['id']}")
            assert response.status_code == 200 and response.json() == record["summary"]
        ids = [h["id"] for h in c.get("/v1/hands").json()["hands"]]
        assert ids == [*hand_names(), described["id"], imported["id"]]
    assert (tmp_path / "store/hands" / imported["id"] / "toy/toy.urdf").read_text() == TOY_URDF


def test_stored_description_rebuilds_the_hand(client):
    record = upload(client, zip_of({"toy/toy.urdf": TOY_URDF})).json()
    from planner.hands.description import hand_from_dict

    description = client.app.state.store.get_hand_description(record["id"])
    assert close(json_of(hand_summary(hand_from_dict(description))), record["summary"])


def test_unknown_hand_is_404(client):
    assert_problem(client.get("/v1/hands/" + "0" * 64), 404, "unknown hand")
    assert_problem(client.get("/v1/hands/no-such-hand"), 404, "built-in: planar-two-finger")
    # a path is not a hand name: nothing is read from disk
    assert_problem(client.get("/v1/hands/..%2Fpyproject.toml"), 404)


@pytest.mark.parametrize(
    ("body", "detail"),
    [
        (PLANAR | {"colour": "red"}, "body: colour: unknown field"),
        ({k: v for k, v in PLANAR.items() if k != "fingers"}, "fingers: missing"),
        (PLANAR | {"mu": -1}, "body: mu: must be >= 0"),
        (PLANAR | {"fingers": []}, "fingers: must not be empty"),
        ({**PLANAR, "contact_model": "soft"}, "soft"),
        (
            {
                "name": "x",
                "source": {"format": "urdf", "file": "/etc/passwd", "palm": "a", "tips": ["b"]},
            },
            "source: a description that imports a URDF or MJCF file cannot be uploaded alone",
        ),
        ([1, 2], "body"),
    ],
)
def test_bad_description_bodies_are_422(client, body, detail):
    body = assert_problem(client.post("/v1/hands", json=body), 422, detail)
    if isinstance(body, dict) and "source" not in detail:
        assert body["title"] in ("Invalid hand", "Invalid request")


def test_hand_error_message_is_the_planner_message(client):
    from planner.hands.description import HandError, hand_from_dict

    bad = PLANAR | {"fingers": [PLANAR["fingers"][0] | {"tip": {"shape": "cone"}}]}
    with pytest.raises(HandError) as expected:
        hand_from_dict(bad, "body")
    body = assert_problem(client.post("/v1/hands", json=bad), 422)
    assert body["detail"] == str(expected.value)
    assert body["type"] == "tag:grasp-planner,2026:invalid-hand"


@pytest.mark.parametrize(
    ("filename", "content", "status", "detail"),
    [
        ("hand.txt", PLANAR_YAML, 415, "must end in .yaml, .yml, .json"),
        ("hand.urdf", TOY_URDF, 415, "POST /v1/hands/archives"),
        ("hand.yaml", b"name: [unclosed", 422, "hand.yaml: not valid YAML"),
        ("hand.json", b"{bad", 422, "hand.json: not valid JSON"),
        ("hand.yaml", b"\xff\xfe\x00", 422, "hand.yaml: not UTF-8 text"),
        ("hand.yaml", b"- 1\n- 2\n", 422, "must be a mapping"),
        ("hand.yaml", PLANAR_YAML.replace(b"mu: 0.5", b"mu: .nan"), 422, "mu: must be finite"),
        (
            "hand.yaml",
            b"a: &a [x, x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
            b"c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c]\n"
            b"e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]\nf: [*e, *e, *e, *e, *e, *e, *e, *e]\n",
            422,
            "YAML aliases expanded",
        ),
    ],
)
def test_bad_description_files(client, filename, content, status, detail):
    response = client.post("/v1/hands/descriptions", files={"file": (filename, content)})
    assert_problem(response, status, detail)


def test_description_file_too_large_is_413(tmp_path):
    with make_client(tmp_path, max_hand_file_bytes=100) as c:
        response = c.post("/v1/hands/descriptions", files={"file": ("p.yaml", PLANAR_YAML)})
        assert_problem(response, 413, "exceeds 100 bytes")


def test_missing_description_file_is_422(client):
    assert_problem(client.post("/v1/hands/descriptions", data={"x": "1"}), 422, "file")


# archives --------------------------------------------------------------------------------------


@pytest.mark.parametrize("packer", [zip_of, tgz_of], ids=["zip", "tar.gz"])
def test_urdf_archive_upload(client, tmp_path, packer):
    content = packer({"toy/": b"", "toy/toy.urdf": TOY_URDF, "toy/README": "a toy"})
    if packer is tgz_of:
        content = packer({"toy/toy.urdf": TOY_URDF, "toy/README": "a toy"})
    response = upload(client, content, "toy.zip" if packer is zip_of else "toy.tar.gz")
    assert response.status_code == 201, response.text
    record = response.json()
    assert record["format"] == "urdf"
    assert record["parameters"] == {**URDF_FIELDS, "format": "urdf", "tip_radius": 0.008}
    path = tmp_path / "toy.urdf"
    path.write_text(TOY_URDF)
    hand = hand_from_urdf(path, palm="palm", tips=["a_tip", "b_tip"], tip_radius=0.008)
    expected = json_of(hand_summary(hand)) | {"source": "toy/toy.urdf"}
    assert close(record["summary"], expected)
    assert close(client.get(f"/v1/hands/{record['id']}").json(), expected)
    kept = tmp_path / "store/hands" / record["id"]
    assert sorted(p.relative_to(kept).as_posix() for p in kept.rglob("*")) == [
        "toy",
        "toy/README",
        "toy/toy.urdf",
    ]
    assert stat.S_IMODE((kept / "toy/toy.urdf").stat().st_mode) == 0o644
    assert not staging_dirs(tmp_path)
    # the same archive and fields: the same id, 200; other fields: another hand
    again = upload(client, content, tips="a_tip, b_tip")
    assert again.status_code == 200 and again.json()["id"] == record["id"]
    renamed = upload(client, content, name="renamed")
    assert renamed.status_code == 201 and renamed.json()["summary"]["name"] == "renamed"


def test_mjcf_archive_upload_with_mesh_folder(client, tmp_path):
    content = tgz_of({"model/toy.xml": TOY_MJCF})
    fields = {"model": "model/toy.xml", "palm": "palm", "tips": "a_tip,b_site"}
    response = client.post(
        "/v1/hands/archives",
        files={"archive": ("toy.tgz", content)},
        data=fields | {"tip_radius": "0.006", "patch_radius": "0.002"},
    )
    assert response.status_code == 201, response.text
    path = tmp_path / "toy.xml"
    path.write_text(TOY_MJCF)
    hand = hand_from_mjcf(
        path, palm="palm", tips=["a_tip", "b_site"], tip_radius=0.006, patch_radius=0.002
    )
    expected = json_of(hand_summary(hand)) | {"source": "model/toy.xml"}
    assert response.json()["format"] == "mjcf"
    assert close(response.json()["summary"], expected)


def test_urdf_with_a_mesh_inside_the_archive(client):
    stl = (ROOT / "meshes/box.stl").read_bytes()
    content = zip_of(
        {"h/hand.urdf": MESH_URDF.format(mesh="meshes/box.stl"), "h/meshes/box.stl": stl}
    )
    response = upload(client, content, model="h/hand.urdf", palm="palm", tips="tip")
    assert response.status_code == 201, response.text


SYMLINK = stat.S_IFLNK | 0o777


@pytest.mark.parametrize(
    ("content", "detail"),
    [
        (zip_of({"../evil.urdf": TOY_URDF}), "'..' (path traversal) is not allowed"),
        (zip_of({"toy/../../evil": "x"}), "'..' (path traversal)"),
        (zip_of({"/etc/evil": "x"}), "absolute paths are not allowed"),
        (zip_of({"C:/evil": "x"}), "absolute paths are not allowed"),
        (zip_of({"toy\\..\\evil": "x"}), "backslash"),
        (zip_of({"toy/link": "/etc/passwd"}, {"toy/link": SYMLINK}), "symbolic link"),
        (zip_of({"dev": ""}, {"dev": stat.S_IFCHR | 0o644}), "device file"),
        (zip_of({"a": "x", "a/b": "y"}), "is a file and also a folder"),
        (tgz_of({"../evil": "x"}), "'..' (path traversal)"),
        (tgz_of({"/abs/evil": "x"}), "absolute paths"),
        (tgz_of({}, [tar_info("l", tarfile.SYMTYPE, linkname="/etc/passwd")]), "symbolic link"),
        (tgz_of({"a": "x"}, [tar_info("b", tarfile.LNKTYPE, linkname="a")]), "hard link"),
        (tgz_of({}, [tar_info("d", tarfile.CHRTYPE, devmajor=1, devminor=3)]), "device file"),
        (tgz_of({}, [tar_info("d", tarfile.BLKTYPE)]), "device file"),
        (tgz_of({}, [tar_info("f", tarfile.FIFOTYPE)]), "FIFO"),
    ],
)
def test_unsafe_archives_are_refused(client, tmp_path, content, detail):
    body = assert_problem(upload(client, content), 422, detail)
    assert body["title"] == "Invalid archive"
    assert body["type"] == "tag:grasp-planner,2026:invalid-archive"
    assert not staging_dirs(tmp_path)
    assert not (tmp_path / "evil").exists() and not (tmp_path / "store/evil").exists()
    assert client.get("/v1/hands").json()["hands"][-1]["origin"] != "uploaded"


def test_duplicate_members_are_refused(client):
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as archive:
        for data in (b"x", b"y"):
            info = tarfile.TarInfo("toy/toy.urdf")
            info.size = 1
            archive.addfile(info, io.BytesIO(data))
    assert_problem(upload(client, buffer.getvalue()), 422, "appears twice")


def test_encrypted_zip_member_is_refused(client):
    content = bytearray(zip_of({"toy/toy.urdf": TOY_URDF}))
    # set bit 0 (encrypted) of the general purpose flags in the local and central headers
    for signature, offset in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        at = content.index(signature) + offset
        content[at] |= 0x1
    assert_problem(upload(client, bytes(content)), 422, "encrypted")


@pytest.mark.parametrize(
    ("content", "filename", "status", "detail"),
    [
        (TOY_URDF.encode(), "toy.urdf", 415, "neither a zip nor a gzip-compressed tar"),
        (b"", "empty.zip", 415, ".zip or .tar.gz"),
        (b"Rar!\x1a\x07\x00", "toy.rar", 415, ".zip or .tar.gz"),
        (zip_of({"toy/toy.urdf": TOY_URDF})[:60], "cut.zip", 422, "zip archive cannot be read"),
        (tgz_of({"toy/toy.urdf": TOY_URDF})[:40], "cut.tgz", 422, "tar.gz archive cannot be read"),
        (b"\x1f\x8b" + b"\x00" * 30, "junk.tgz", 422, "tar.gz archive cannot be read"),
        (
            __import__("gzip").compress(b"not a tar at all" * 100),
            "plain.gz",
            422,
            "tar.gz archive cannot be read",
        ),
    ],
)
def test_unreadable_archives(client, content, filename, status, detail):
    assert_problem(upload(client, content, filename), status, detail)


@pytest.mark.parametrize("packer", [zip_of, tgz_of], ids=["zip", "tar.gz"])
def test_archive_limits_are_413(tmp_path, packer):
    with make_client(tmp_path, max_archive_members=3, max_archive_bytes=5000) as c:
        many = packer({f"toy/{i}.txt": "x" for i in range(4)})
        assert_problem(upload(c, many), 413, "more than 3 members (files and folders); at most 3")
        big = packer({"toy/toy.urdf": TOY_URDF, "toy/big.bin": b"\0" * 5000})
        assert_problem(upload(c, big), 413, "more than 5000 bytes uncompressed; at most 5000")
        assert upload(c, packer({"toy/toy.urdf": TOY_URDF})).status_code == 201
        assert not staging_dirs(tmp_path)


def test_gzip_bomb_is_stopped_while_decompressing(tmp_path):
    import gzip

    bomb = gzip.compress(b"\0" * 3_000_000)  # tar end-of-archive blocks, 3 MB of them
    with make_client(tmp_path, max_archive_members=10, max_archive_bytes=1000) as c:
        assert_problem(upload(c, bomb, "bomb.tgz"), 413, "uncompresses to more than")


def test_archive_upload_too_large_is_413(tmp_path):
    content = zip_of({"toy/toy.urdf": TOY_URDF})
    with make_client(tmp_path, max_upload_bytes=len(content) - 1) as c:
        assert_problem(upload(c, content), 413, f"exceeds {len(content) - 1} bytes")


@pytest.mark.parametrize(
    ("fields", "title", "detail"),
    [
        ({"model": "toy/other.urdf"}, "Invalid archive", "model: no file 'toy/other.urdf'"),
        (
            {"model": "toy/other.urdf"},
            "Invalid archive",
            "its model files (.urdf, .xml, .mjcf): toy/toy.urdf",
        ),
        ({"model": "../toy.urdf"}, "Invalid archive", "model '../toy.urdf': '..'"),
        ({"model": "/toy/toy.urdf"}, "Invalid archive", "absolute paths"),
        ({"model": "toy/README"}, "Invalid archive", "format: not given"),
        ({"format": "sdf"}, "Invalid request", "format"),
        ({"palm": "nope"}, "Invalid hand model", "unknown palm link 'nope'"),
        ({"tips": "a_tip,nope"}, "Invalid hand model", "unknown fingertip link 'nope'"),
        ({"tips": "a_tip,a_tip"}, "Invalid hand model", "tips must be distinct"),
        ({"tips": ","}, "Invalid hand model", "tips must be a non-empty list"),
        ({"tip_radius": "nan"}, "Invalid hand model", "tip_radius"),
        ({"tip_radius": "-1"}, "Invalid hand model", "tip_radius"),
        ({"tip_radius": "big"}, "Invalid request", "tip_radius"),
        ({"patch_radius": "inf"}, "Invalid hand model", "patch_radius"),
        ({"format": "mjcf"}, "Invalid hand model", "MuJoCo cannot load this MJCF"),
    ],
)
def test_bad_archive_fields_are_422(client, tmp_path, fields, title, detail):
    content = zip_of({"toy/toy.urdf": TOY_URDF, "toy/README": "x"})
    body = assert_problem(upload(client, content, **fields), 422, detail)
    assert body["title"] == title
    assert str(tmp_path) not in body["detail"]  # no server paths
    assert not staging_dirs(tmp_path)


def test_missing_archive_fields_are_422(client):
    content = zip_of({"toy/toy.urdf": TOY_URDF})
    response = client.post("/v1/hands/archives", files={"archive": ("t.zip", content)})
    assert_problem(response, 422, "model: Field required")
    response = client.post(
        "/v1/hands/archives", files={"archive": ("t.zip", content)}, data={"model": "toy/toy.urdf"}
    )  # palm and tips: required with a model file, not with a description
    assert_problem(response, 422, "palm: required with a model file ('toy/toy.urdf')")


@pytest.mark.parametrize(
    ("files", "detail"),
    [
        ({"h/hand.urdf": MESH_URDF.format(mesh="../outside.stl")}, "outside"),
        ({"h/hand.urdf": MESH_URDF.format(mesh="/etc/passwd")}, "passwd"),
        ({"h/hand.urdf": MESH_URDF.format(mesh="meshes/missing.stl")}, "missing.stl"),
        ({"h/hand.urdf": "<robot"}, "not well-formed XML"),
        ({"h/hand.urdf": "<robot name='x'/>"}, "unknown palm link"),
    ],
)
def test_importer_errors_are_422_without_server_paths(client, tmp_path, files, detail):
    response = upload(client, zip_of(files), model="h/hand.urdf", palm="palm", tips="tip")
    body = assert_problem(response, 422, detail)
    assert body["title"] == "Invalid hand model"
    assert str(tmp_path) not in body["detail"]
    assert not staging_dirs(tmp_path)


# a description with its files, in one archive ----------------------------------------------


def imported_description(tmp_path: Path) -> tuple[bytes, dict]:
    """What `grasp-planner hands import` writes next to its model, zipped as a project."""
    from planner.cli import main

    project = tmp_path / "project"
    (project / "models").mkdir(parents=True)
    (project / "hands").mkdir()
    (project / "models" / "toy.urdf").write_text(TOY_URDF)
    out = project / "hands" / "toy.yaml"
    argv = ["hands", "import", str(project / "models/toy.urdf"), "--palm", "palm"]
    assert main([*argv, "--tips", "a_tip,b_tip", "--tip-radius", "0.008", "--out", str(out)]) == 0
    members = {
        "hands/toy.yaml": out.read_text(),
        "models/toy.urdf": TOY_URDF,
    }
    return zip_of(members), hand_summary(load_hand(out))


def post_archive(client, content: bytes, **fields):
    return client.post("/v1/hands/archives", files={"archive": ("p.zip", content)}, data=fields)


def test_a_described_model_uploads_in_one_archive(client, tmp_path, capsys):
    content, local = imported_description(tmp_path)
    capsys.readouterr()
    response = post_archive(client, content, model="hands/toy.yaml")
    assert response.status_code == 201, response.text
    record = response.json()
    assert record["format"] == "urdf" and record["parameters"] == {"description": "hands/toy.yaml"}
    assert close(record["summary"], json_of(local) | {"source": "hands/toy.yaml"})
    assert close(client.get(f"/v1/hands/{record['id']}").json(), record["summary"])
    again = post_archive(client, content, model="hands/toy.yaml")  # the same upload: 200
    assert again.status_code == 200 and again.json()["id"] == record["id"]


@pytest.mark.parametrize(
    ("file", "detail"),
    [
        ("/etc/passwd", "must be a path relative to the description that stays inside"),
        ("../../outside.urdf", "must be a path relative to the description that stays inside"),
        ("../models/missing.urdf", "no such file"),
    ],
)
def test_a_description_reaching_outside_its_archive_is_refused(client, tmp_path, file, detail):
    description = {
        "name": "toy",
        "source": {"format": "urdf", "file": file, "palm": "palm", "tips": ["a_tip", "b_tip"]},
    }
    content = zip_of({"hands/toy.json": json.dumps(description), "models/toy.urdf": TOY_URDF})
    response = post_archive(client, content, model="hands/toy.json")
    assert_problem(response, 422, detail)
    assert str(tmp_path) not in response.text  # no server path in the answer
    assert not staging_dirs(tmp_path)


def test_fields_a_description_gives_are_refused_and_a_model_needs_palm_and_tips(client, tmp_path):
    content, _ = imported_description(tmp_path)
    response = post_archive(client, content, model="hands/toy.yaml", palm="palm")
    assert_problem(response, 422, "palm: the description 'hands/toy.yaml' gives it")
    response = post_archive(client, content, model="models/toy.urdf", tips="a_tip")
    assert_problem(response, 422, "palm: required with a model file ('models/toy.urdf')")
