"""Build a ROS 2 interface package that PyPI does not carry into this virtual environment (`make` runs it).

    python ros2_ws/interfaces/build.py tf2_msgs [--force]

The ROS wheels on PyPI ship common_interfaces but not tf2_msgs, whose TFMessage /tf and /tf_static need.
This does what colcon and ament_cmake do for a message package, with the rosidl generators and headers
the wheels install: generate the C, Python and type-support sources from the package's .idl files
(ros2_ws/interfaces/<package>/msg/), compile them with the system's C/C++ compiler against the
environment's libraries, and install the libraries into <venv>/lib (on the bootstrapper's
LD_LIBRARY_PATH), the Python package into site-packages and the definitions into <venv>/share. Does
nothing when the package imports already (unless --force).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEPENDENCIES = {"tf2_msgs": ("geometry_msgs", "std_msgs", "builtin_interfaces")}
TYPESUPPORTS = ("rosidl_typesupport_fastrtps_c", "rosidl_typesupport_introspection_c")


def _run(cmd: list[str]) -> None:
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode:
        sys.exit(f"build.py: failed ({result.returncode}): {' '.join(cmd)}\n{result.stdout}{result.stderr}")


def _generate(package: str, idl_files: list[str], out: Path) -> dict[str, list[Path]]:
    """Sources per generator, written below out/<generator>/<package>/ (the include layout <package>/msg/...)."""
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    from rosidl_generator_c.cli import GenerateC
    from rosidl_generator_py.cli import GeneratePython
    from rosidl_typesupport_c.cli import GenerateCTypesupport
    from rosidl_typesupport_fastrtps_c.cli import GenerateFastRTPSCTypesupport
    from rosidl_typesupport_introspection_c.cli import GenerateIntrospectionCTypesupport

    share = str(Path(sys.prefix) / "share")
    sources = {}
    for key, generator in (("c", GenerateC), ("py", GeneratePython), ("typesupport_c", GenerateCTypesupport),
                           ("fastrtps_c", GenerateFastRTPSCTypesupport),
                           ("introspection_c", GenerateIntrospectionCTypesupport)):
        files = generator(key).generate(package, idl_files, [share], out / key / package)
        sources[key] = [Path(f) for f in files if str(f).endswith((".c", ".cpp"))]
    return sources


def _compile(sources: list[Path], target: Path, includes: list[Path], libs: list[str], cxx: bool) -> None:
    compiler = os.environ.get("CXX", "c++") if cxx else os.environ.get("CC", "cc")
    lib_dir = Path(sys.prefix) / "lib"
    cmd = [compiler, "-shared", "-fPIC", "-O2", "-w", *(["-std=c++17"] if cxx else []), *map(str, sources),
           *(f"-I{i}" for i in includes), f"-L{lib_dir}", f"-Wl,-rpath,{lib_dir}", *(f"-l{lib}" for lib in libs),
           "-o", str(target)]
    _run(cmd)


def build(package: str) -> None:
    prefix = Path(sys.prefix)
    lib, site = prefix / "lib", Path(sysconfig.get_paths()["platlib"])
    idl_dir = HERE / package
    idl_files = [f"{idl_dir}:{p.relative_to(idl_dir)}" for p in sorted(idl_dir.glob("msg/*.idl"))]
    deps = DEPENDENCIES[package]
    with tempfile.TemporaryDirectory(prefix=f"build-{package}-") as tmp:
        out = Path(tmp)
        src = _generate(package, idl_files, out)
        import numpy

        includes = [out / key for key in ("c", "fastrtps_c", "introspection_c")]
        includes += [prefix / "include", *sorted(p for p in (prefix / "include").iterdir() if p.is_dir())]
        includes += [Path(sysconfig.get_paths()["include"]), Path(numpy.get_include())]
        own = f"{package}__rosidl_generator_c"
        dep_libs = {ts: [f"{d}__{ts}" for d in deps] for ts in ("rosidl_generator_c", *TYPESUPPORTS,
                                                                "rosidl_typesupport_c", "rosidl_generator_py")}
        _compile(src["c"], lib / f"lib{own}.so", includes,
                 [*dep_libs["rosidl_generator_c"], "rosidl_runtime_c", "rcutils"], cxx=False)
        _compile(src["introspection_c"], lib / f"lib{package}__rosidl_typesupport_introspection_c.so", includes,
                 [own, *dep_libs["rosidl_typesupport_introspection_c"], "rosidl_runtime_c"], cxx=False)
        _compile(src["fastrtps_c"], lib / f"lib{package}__rosidl_typesupport_fastrtps_c.so", includes,
                 [own, *dep_libs["rosidl_typesupport_fastrtps_c"], "rosidl_typesupport_fastrtps_c",
                  "rosidl_typesupport_fastrtps_cpp", "fastcdr", "rmw", "rosidl_runtime_c", "rcutils"], cxx=True)
        _compile(src["typesupport_c"], lib / f"lib{package}__rosidl_typesupport_c.so", includes,
                 [own, "rosidl_typesupport_c", "rosidl_runtime_c"], cxx=True)
        messages = [s for s in src["py"] if s.parent.name == "msg"]
        _compile(messages, lib / f"lib{package}__rosidl_generator_py.so", includes,
                 [own, *dep_libs["rosidl_generator_py"], *dep_libs["rosidl_generator_c"], "rosidl_runtime_c"],
                 cxx=False)
        target = site / package
        shutil.rmtree(target, ignore_errors=True)
        (target / "msg").mkdir(parents=True)
        (target / "__init__.py").write_text("")
        for py in (out / "py" / package / "msg").glob("*.py"):
            shutil.copy(py, target / "msg" / py.name)
        for entry in (s for s in src["py"] if s.parent.name != "msg"):  # _<package>_s.ep.<typesupport>.c
            typesupport = entry.name.split(".")[-2]
            _compile([entry], target / f"{package}_s__{typesupport}.so", includes,
                     [f"{package}__rosidl_generator_py", own, f"{package}__{typesupport}", "rosidl_runtime_c",
                      *dep_libs["rosidl_generator_py"]], cxx=False)
        share = prefix / "share" / package
        (share / "msg").mkdir(parents=True, exist_ok=True)
        for idl in idl_dir.glob("msg/*.idl"):
            shutil.copy(idl, share / "msg" / idl.name)
        for description in (out / "c" / package / "msg").glob("*.json"):
            shutil.copy(description, share / "msg" / description.name)
        index = prefix / "share" / "ament_index" / "resource_index" / "packages"
        index.mkdir(parents=True, exist_ok=True)
        (index / package).write_text("")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("package", choices=sorted(DEPENDENCIES))
    parser.add_argument("--force", action="store_true", help="rebuild even when the package imports")
    args = parser.parse_args()
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != HERE]  # not the .idl folder of that name
    if not args.force and importlib.util.find_spec(args.package) is not None:
        return
    build(args.package)
    print(f"built {args.package} into {sys.prefix}")


if __name__ == "__main__":
    main()
