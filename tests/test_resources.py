"""powergrasp.resources: the files a URDF names (``package://``, ``file://``, absolute, relative), ROS_PACKAGE_PATH,
the models of the example-robot-data wheel, and what happens when a file is not there."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from powergrasp.resources import example_robot_data_dir, package_dirs_for, resolve_uri

ALLEGRO = "allegro_hand_description/urdf/allegro_right_hand.urdf"


def touch(path: Path, text: str = "solid x\nendsolid x\n") -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


@pytest.fixture(autouse=True)
def _no_ros_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)


@pytest.fixture
def fresh_erd_dir() -> Iterator[None]:
    """example_robot_data_dir() is cached: clear it around a test that changes its environment variable."""
    example_robot_data_dir.cache_clear()
    yield
    example_robot_data_dir.cache_clear()


# ----------------------------------------------------------------------------------------------- package://


def test_package_found_in_an_ancestor_folder_of_the_urdf(tmp_path):
    """ws/src/my_hand/urdf/hand.urdf names package://my_hand/meshes/palm.stl: my_hand is the URDF's grandparent."""
    urdf = touch(tmp_path / "ws" / "src" / "my_hand" / "urdf" / "hand.urdf", "<robot/>")
    mesh = touch(tmp_path / "ws" / "src" / "my_hand" / "meshes" / "palm.stl")
    assert resolve_uri("package://my_hand/meshes/palm.stl", urdf) == mesh


def test_package_found_as_a_folder_beside_an_ancestor(tmp_path):
    """The package folder is a sibling of the URDF's folder (a checkout holding several packages)."""
    urdf = touch(tmp_path / "robots" / "urdf" / "hand.urdf", "<robot/>")
    mesh = touch(tmp_path / "robots" / "hand_meshes" / "link.dae")
    assert resolve_uri("package://hand_meshes/link.dae", urdf) == mesh


def test_package_in_ros_package_path(tmp_path, monkeypatch):
    """Each ROS_PACKAGE_PATH entry is a package itself or a folder of packages; empty entries are ignored."""
    urdf = touch(tmp_path / "elsewhere" / "hand.urdf", "<robot/>")
    share = tmp_path / "opt" / "share"
    mesh_a = touch(share / "pkg_a" / "meshes" / "a.stl")
    mesh_b = touch(tmp_path / "pkg_b" / "b.stl")
    assert resolve_uri("package://pkg_a/meshes/a.stl", urdf) is None
    monkeypatch.setenv("ROS_PACKAGE_PATH", f"{share}::{tmp_path / 'pkg_b'}")
    assert resolve_uri("package://pkg_a/meshes/a.stl", urdf) == mesh_a
    assert resolve_uri("package://pkg_b/b.stl", urdf) == mesh_b
    dirs = package_dirs_for(urdf)
    assert dirs[-2:] == [share, tmp_path / "pkg_b"]  # the variable's folders come last, in its order


def test_extra_folders_come_first_and_nothing_is_listed_twice(tmp_path, monkeypatch):
    urdf = touch(tmp_path / "a" / "b" / "hand.urdf", "<robot/>")
    near = touch(tmp_path / "a" / "pkg" / "m.stl")
    extra = tmp_path / "mine"
    mine = touch(extra / "pkg" / "m.stl")
    assert resolve_uri("package://pkg/m.stl", urdf) == near
    assert resolve_uri("package://pkg/m.stl", urdf, [extra]) == mine  # most specific first
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(urdf.resolve().parent.parent))  # already an ancestor of the URDF
    dirs = package_dirs_for(urdf, [extra])
    assert dirs[0] == extra and dirs[1] == urdf.resolve().parent
    assert len(dirs) == len(set(dirs))


def test_package_without_a_urdf_path_uses_only_the_known_folders(tmp_path, monkeypatch):
    mesh = touch(tmp_path / "pkg" / "m.stl")
    assert resolve_uri("package://pkg/m.stl") is None
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path))
    assert resolve_uri("package://pkg/m.stl") == mesh


@pytest.mark.parametrize("uri", ["package://my_hand/meshes/none.stl", "package://no_such_package/meshes/palm.stl",
                                 "package://my_hand/meshes", "package://my_hand"])
def test_missing_package_file_is_none(tmp_path, uri):
    """A file that is not there, an unknown package, a folder instead of a file: not found (None), no exception."""
    urdf = touch(tmp_path / "my_hand" / "urdf" / "hand.urdf", "<robot/>")
    touch(tmp_path / "my_hand" / "meshes" / "palm.stl")
    assert resolve_uri(uri, urdf) is None


# ----------------------------------------------------------------------------------------------- other URIs


def test_relative_absolute_and_file_uris(tmp_path):
    urdf = touch(tmp_path / "robot" / "urdf" / "hand.urdf", "<robot/>")
    mesh = touch(tmp_path / "robot" / "meshes" / "a b.stl")
    assert resolve_uri("../meshes/a b.stl", urdf).resolve() == mesh.resolve()  # relative to the URDF's folder
    assert resolve_uri(str(mesh), urdf) == mesh  # absolute
    assert resolve_uri(str(mesh)) == mesh
    assert resolve_uri("file://" + str(mesh).replace(" ", "%20"), urdf) == mesh  # file:// with %-escapes
    assert resolve_uri("file://" + str(mesh)) == mesh


def test_relative_path_is_relative_to_the_urdf_not_the_working_folder(tmp_path, monkeypatch):
    urdf = touch(tmp_path / "robot" / "hand.urdf", "<robot/>")
    touch(tmp_path / "cwd" / "m.stl")
    monkeypatch.chdir(tmp_path / "cwd")
    assert resolve_uri("m.stl", urdf) is None
    here = touch(tmp_path / "robot" / "m.stl")
    assert resolve_uri("m.stl", urdf).resolve() == here.resolve()


@pytest.mark.parametrize("uri", ["meshes/none.stl", "/no/such/file.stl", "file:///no/such/file.stl", "meshes"])
def test_missing_files_are_none(tmp_path, uri):
    urdf = touch(tmp_path / "hand.urdf", "<robot/>")
    (tmp_path / "meshes").mkdir()
    assert resolve_uri(uri, urdf) is None


# ----------------------------------------------------------------------------------------------- example-robot-data


def test_example_robot_data_models_are_found():
    """example-robot-data is a dependency: its robots folder is found, and its models resolve by package name and by
    the ``package://example-robot-data/robots/...`` form of its own URDFs."""
    d = example_robot_data_dir()
    assert d is not None and d.name == "robots" and d.parent.name == "example-robot-data"
    assert (d / ALLEGRO).is_file()
    assert resolve_uri(f"package://{ALLEGRO}") == d / ALLEGRO
    assert resolve_uri(f"package://example-robot-data/robots/{ALLEGRO}").resolve() == (d / ALLEGRO).resolve()
    dirs = package_dirs_for(None)
    assert d in dirs and d.parent in dirs


def test_example_robot_data_dir_variable_overrides_the_search(tmp_path, monkeypatch, fresh_erd_dir):
    found = example_robot_data_dir()
    robots = tmp_path / "share" / "example-robot-data" / "robots"
    mesh = touch(robots / "my_description" / "meshes" / "m.stl")
    monkeypatch.setenv("EXAMPLE_ROBOT_DATA_MODEL_DIR", str(robots))
    example_robot_data_dir.cache_clear()
    assert example_robot_data_dir() == robots
    assert resolve_uri("package://my_description/meshes/m.stl") == mesh
    # a variable naming no folder is ignored: the search finds the wheel's folder again
    monkeypatch.setenv("EXAMPLE_ROBOT_DATA_MODEL_DIR", str(tmp_path / "nowhere"))
    example_robot_data_dir.cache_clear()
    assert example_robot_data_dir() == found
