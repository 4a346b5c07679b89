"""World files: the documented example parses; bad input names the file, the entry, the field."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import pytest

from sim.textures import KINDS, procedural_texture
from sim.world import World, bundled_worlds, resolve_spec
from sim.worldfile import ImageTexture, ProceduralTexture, load_world_file, parse_world
from topo_nav.errors import InputError, WorldSpecError

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "world-format.md"

MINIMAL = """
[floor]
size = [4.0, 3.0]
"""


def _doc_example() -> str:
    text = DOC.read_text(encoding="utf-8")
    blocks = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    assert blocks, "docs/world-format.md has no ```toml example"
    return blocks[0]


def _write(tmp_path: Path, body: str, name: str = "w.toml") -> Path:
    path = tmp_path / name
    path.write_text(MINIMAL + body, encoding="utf-8")
    return path


def test_documented_example_parses_into_the_described_values():
    data = tomllib.loads(_doc_example())
    spec = parse_world(data, "docs/world-format.md", DOC.parent)
    assert spec.name == "example"
    assert spec.start == pytest.approx((1.0, 1.0, math.radians(45.0)))
    assert spec.places == {"home": (1.0, 1.0), "far_corner": (4.8, 3.6)}
    assert spec.floor.size == (6.0, 5.0)
    assert len(spec.walls) == 4 and spec.walls[3].height == 2.0 and spec.walls[0].height == 2.4
    assert spec.walls[1].thickness == 0.15
    assert spec.walls[2].material.texture is None and spec.walls[2].material.color == (
        0.8,
        0.75,
        0.6,
    )
    tex = spec.walls[0].material.texture
    assert isinstance(tex, ProceduralTexture) and (tex.kind, tex.seed, tex.scale) == (
        "bricks",
        2,
        1.5,
    )
    assert spec.boxes[0].yaw == pytest.approx(math.radians(20.0))
    assert spec.boxes[1].z == 1.2
    assert spec.cylinders[0].radius == 0.2
    assert spec.meshes[0].scale == (0.8, 0.8, 0.8) and spec.meshes[0].path.name == "planter.obj"
    assert spec.people[0].mode == "pingpong" and spec.people[0].waypoints == (
        (1.5, 4.0),
        (4.5, 4.0),
    )
    assert spec.light.color == (1.0, 1.0, 0.95)


def test_documented_example_builds_a_world():
    spec = parse_world(tomllib.loads(_doc_example()), "docs/world-format.md", DOC.parent)
    with World(spec) as world:
        assert len(world.body_ids["wall"]) == 4
        assert len(world.body_ids["mesh"]) == 1 and len(world.body_ids["person"]) == 1
        assert world.is_reachable(*spec.places["home"])


def test_image_texture_path_is_relative_to_the_file(tmp_path):
    import cv2

    (tmp_path / "tex").mkdir()
    cv2.imwrite(str(tmp_path / "tex" / "a.png"), procedural_texture("noise", 1, pixels=32))
    path = _write(tmp_path, '[[box]]\ncenter = [1, 1]\nsize = [1, 1, 1]\ntexture = "tex/a.png"\n')
    spec = load_world_file(path)
    tex = spec.boxes[0].material.texture
    assert isinstance(tex, ImageTexture) and tex.path == (tmp_path / "tex" / "a.png").resolve()
    with World(spec) as world:  # loads the image into PyBullet
        assert world.body_ids["box"]


@pytest.mark.parametrize("kind", KINDS)
def test_procedural_textures_are_seeded(kind):
    a = procedural_texture(kind, 5, pixels=64)
    assert a.shape == (64, 64, 3) and a.dtype.name == "uint8"
    assert (a == procedural_texture(kind, 5, pixels=64)).all()
    assert (a != procedural_texture(kind, 6, pixels=64)).any()
    assert a.std() > 5  # has texture, not a flat colour


# ------------------------------------------------------------------ bad input


def test_unknown_world_name_lists_the_bundled_ones():
    with pytest.raises(WorldSpecError) as err:
        resolve_spec("ofice")
    msg = str(err.value)
    assert "ofice" in msg
    for name in ("office", "corridor_loop", "two_rooms"):
        assert name in msg
    assert set(bundled_worlds()) >= {"office", "corridor_loop", "two_rooms"}


@pytest.mark.parametrize("spec", ["random:abc", "random"])
def test_bad_random_specs(spec):
    with pytest.raises(WorldSpecError, match="random"):
        resolve_spec(spec)


def test_seed_only_for_random_worlds():
    with pytest.raises(WorldSpecError, match="seed"):
        resolve_spec("office", seed=3)
    with pytest.raises(WorldSpecError, match="conflicting"):
        resolve_spec("random:3", seed=4)
    assert resolve_spec("random", seed=3) == resolve_spec("random:3")


def test_missing_texture_file_names_the_file(tmp_path):
    path = _write(tmp_path, '[[wall]]\nfrom = [0, 0]\nto = [1, 0]\ntexture = "brick.png"\n')
    with pytest.raises(WorldSpecError) as err:
        load_world_file(path)
    msg = str(err.value)
    assert str(path) in msg and "[[wall]] #1" in msg and str(tmp_path / "brick.png") in msg


def test_missing_mesh_file_names_the_file(tmp_path):
    path = _write(tmp_path, '[[mesh]]\nfile = "chair.obj"\nposition = [1, 1, 0]\n')
    with pytest.raises(WorldSpecError) as err:
        load_world_file(path)
    msg = str(err.value)
    assert str(path) in msg and "[[mesh]] #1" in msg and "field 'file'" in msg
    assert str(tmp_path / "chair.obj") in msg


def test_missing_world_file(tmp_path):
    with pytest.raises(WorldSpecError, match="not found"):
        resolve_spec(str(tmp_path / "nope.toml"))


BAD_ENTRIES = tomllib.loads((ROOT / "tests" / "data" / "bad_world_entries.toml").read_text())


@pytest.mark.parametrize(
    "case", BAD_ENTRIES["case"], ids=[f"{c['entry']}-{c['field']}" for c in BAD_ENTRIES["case"]]
)
def test_malformed_entries_name_file_entry_and_field(tmp_path, case):
    path = _write(tmp_path, case["body"])
    with pytest.raises(WorldSpecError) as err:
        load_world_file(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: {case['entry']}: field '{case['field']}': "), msg
    assert case["words"] in msg, msg


@pytest.mark.parametrize(
    ("floor", "field", "words"),
    [("size = [nan, 3]", "size", "got [nan, 3]"), ("size = [-4, 3]", "size", "(0, 200]"),
     ("size = [4, 1e9]", "size", "(0, 200]"), ("size = [4, 3]\norigin = [inf, 0]", "origin",
     "[-1000, 1000]"), ("size = 4", "size", "expected 2 numbers")],
)  # fmt: skip
def test_bad_floor_numbers_name_the_field(tmp_path, floor, field, words):
    path = tmp_path / "floor.toml"
    path.write_text(f"[floor]\n{floor}\n", encoding="utf-8")
    with pytest.raises(WorldSpecError, match=re.escape(f"{path}: [floor]: field '{field}': ")) as e:
        load_world_file(path)
    assert words in str(e.value)


def test_bad_mesh_scale_names_the_field(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", encoding="utf-8")
    for scale in ("0", "[1, nan, 1]", "1e9"):
        body = f'[[mesh]]\nfile = "m.obj"\nposition = [1, 1, 0]\nscale = {scale}\n'
        path = _write(tmp_path, body)
        with pytest.raises(WorldSpecError, match=r"\[\[mesh\]\] #1: field 'scale': expected"):
            load_world_file(path)


def test_missing_floor_and_bad_toml(tmp_path):
    path = tmp_path / "nofloor.toml"
    path.write_text('name = "x"\n', encoding="utf-8")
    with pytest.raises(WorldSpecError, match=r"field 'floor': missing"):
        load_world_file(path)
    path.write_text("[floor\nsize = 3\n", encoding="utf-8")
    with pytest.raises(WorldSpecError, match="not valid TOML"):
        load_world_file(path)
    path.write_text(MINIMAL + "[box]\ncenter = [1, 1]\n", encoding="utf-8")
    with pytest.raises(WorldSpecError, match=r"array of tables \[\[box\]\]"):
        load_world_file(path)


def test_bad_mesh_contents_name_the_file(tmp_path):
    (tmp_path / "bad.obj").write_text("this is not an obj\n", encoding="utf-8")
    path = _write(tmp_path, '[[mesh]]\nfile = "bad.obj"\nposition = [1, 1, 0]\n')
    spec = load_world_file(path)
    with pytest.raises(WorldSpecError, match=r"bad\.obj"):
        World(spec)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [({"seed": -1}, "texture seed"), ({"pixels": 8}, "texture pixels"),
     ({"pixels": 100_000}, "texture pixels"), ({"kind": "marble"}, "texture kind")],
)  # fmt: skip
def test_procedural_texture_rejects_out_of_range_input(kwargs, words):
    args = {"kind": "noise", "seed": 1} | kwargs
    with pytest.raises(InputError, match=words):
        procedural_texture(args.pop("kind"), args.pop("seed"), **args)


def test_meshes_refuse_faces_cut_into_too_many_squares_before_building_them():
    from sim.shapes import MAX_SQUARES, box_mesh, floor_mesh

    assert len(floor_mesh((200.0, 200.0), cell=0.5).indices) == 400 * 400 * 6
    with pytest.raises(InputError, match=f"at most {MAX_SQUARES:,} squares"):
        floor_mesh((200.0, 200.0), cell=0.01)
    with pytest.raises(InputError, match="finite sides > 0"):
        box_mesh((1.0, math.nan, 1.0))


# --------------------------------------------------------------------------- outdoor tables

_GRASS = '[[scatter]]\ncenter = [2, 1.5]\nradius = 1\ncount = 10\n'
_ROCK = '[[blob]]\ncenter = [2, 1.5]\nsize = [0.5, 0.5, 0.4]\n'


@pytest.mark.parametrize(
    ("body", "entry", "field", "words"),
    [
        (_GRASS.replace("count = 10", "count = 0"), "[[scatter]] #1", "count",
         "expected an integer in [1, 1000], got 0"),
        (_GRASS.replace("count = 10", "count = 500") + "blades = 50\n", "[[scatter]] #1", "count",
         "expected count x blades <= 20,000"),
        (_GRASS + 'kind = "tree"\n', "[[scatter]] #1", "kind",
         "expected one of grass, bush, got 'tree'"),
        (_GRASS + "height = [0.6, 0.2]\n", "[[scatter]] #1", "height",
         "expected [min, max] with min <= max, got [0.6, 0.2]"),
        (_GRASS + "spread = [0, 0.2]\n", "[[scatter]] #1", "spread", "(0, 20]"),
        (_GRASS + "seed = -1\n", "[[scatter]] #1", "seed", "an integer >= 0, got -1"),
        (_GRASS.replace("radius = 1", "radius = nan"), "[[scatter]] #1", "radius", "(0, 200]"),
        (_GRASS + "collision = true\n", "[[scatter]] #1", "collision", "unknown field"),
        (_ROCK + "roughness = 0.8\n", "[[blob]] #1", "roughness", "expected a number in [0, 0.5]"),
        (_ROCK.replace("[0.5, 0.5, 0.4]", "[0.5, 0.5]"), "[[blob]] #1", "size",
         "expected 3 numbers, got 2"),
        (_ROCK + "collision = 1\n", "[[blob]] #1", "collision", "expected true or false, got 1"),
        ("[sky]\nradius = -5\n", "[sky]", "radius", "expected a number in (0, 200], got -5"),
        ("[sky]\ntrees = 2.5\n", "[sky]", "trees", "an integer in [0, 1000], got 2.5"),
        ("[sky]\ntree_height = [8, 3]\n", "[sky]", "tree_height", "min <= max"),
        ("[sky]\nsky_color = [1, 2, 0]\n", "[sky]", "sky_color", "expected numbers in [0, 1]"),
        ("[sky]\nbackdrop = false\nsky_color = [0.5, 0.5, 0.5]\n", "[sky]", "sky_color",
         "only with backdrop = true"),
        ("[sky]\nclouds = 3\n", "[sky]", "clouds", "unknown field"),
    ],
)  # fmt: skip
def test_bad_outdoor_entries_name_file_table_and_field(tmp_path, body, entry, field, words):
    path = _write(tmp_path, body)
    with pytest.raises(WorldSpecError) as err:
        load_world_file(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: {entry}: field '{field}': "), msg
    assert words in msg, msg


def test_outdoor_tables_parse_into_the_values_written(tmp_path):
    body = (_GRASS + 'kind = "bush"\nseed = 4\nheight = [0.5, 0.9]\nspread = [0.3, 0.5]\n'
            'blades = 120\n' + _ROCK + "z = -0.1\nyaw_deg = 90\nroughness = 0.2\nseed = 7\n"
            "[[blob]]\ncenter = [1, 1]\nsize = [2, 2, 1.5]\nz = 2\ncollision = false\n"
            "color = [0.2, 0.5, 0.2]\n[sky]\nseed = 3\nradius = 25\nhill_height = 6\n"
            "trees = 10\nbackdrop = false\n")  # fmt: skip
    spec = load_world_file(_write(tmp_path, body))
    (bush,) = spec.scatter
    assert (bush.kind, bush.seed, bush.count, bush.blades) == ("bush", 4, 10, 120)
    assert bush.height == (0.5, 0.9) and bush.spread == (0.3, 0.5) and bush.radius == 1.0
    assert bush.material.texture is not None  # no colour given: the default grass texture
    rock, canopy = spec.blobs
    assert rock.collision and rock.z == -0.1 and rock.yaw == pytest.approx(math.pi / 2)
    assert (rock.seed, rock.roughness, rock.size) == (7, 0.2, (0.5, 0.5, 0.4))
    assert not canopy.collision and canopy.material.color == (0.2, 0.5, 0.2)
    sky = spec.sky
    assert (sky.seed, sky.radius, sky.hill_height, sky.trees, sky.sky_color) == (3, 25.0, 6.0,
                                                                                  10, None)


def test_every_documented_toml_block_parses(tmp_path):
    blocks = re.findall(r"```toml\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    assert len(blocks) >= 2
    for block in blocks:
        spec = parse_world(tomllib.loads(block), "doc.toml", ROOT / "docs")
        assert spec.floor.size[0] > 0
