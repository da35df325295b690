"""Write NAO's generated model files: nao.urdf (Pinocchio, RViz), nao.xml (MuJoCo, floating
base), nao_fixed.xml (fixed torso), scene.xml (floor and light, includes nao.xml).

    ros2 run nao_retarget export_models --out DIR [--version V6|V5]
"""
from __future__ import annotations

from interaction_ros import blas_threads  # noqa: F401,I001  (first: pins math threads before numpy loads)

import argparse
import os
import sys


def write_all(out, version="V6"):
    from . import nao_model as nm
    os.makedirs(out, exist_ok=True)
    files = {"nao.urdf": nm.urdf(version), "nao.xml": nm.mjcf(version, floating=True),
             "nao_fixed.xml": nm.mjcf(version, floating=False), "scene.xml": nm.scene_xml("nao.xml"),
             "scene_fixed.xml": nm.scene_xml("nao_fixed.xml")}
    for name, text in files.items():
        tmp = os.path.join(out, f".{name}.tmp")
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, os.path.join(out, name))
    return [os.path.join(out, n) for n in files]


def main(argv=None):
    from interaction_learning.cli.args import ArgumentParser, output_folder
    ap = ArgumentParser(prog="export_models", description=__doc__,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=output_folder, help="output folder")
    ap.add_argument("--version", choices=["V6", "V5"], default="V6", help="NAO version (head mass)")
    args = ap.parse_args(argv)
    for p in write_all(args.out, args.version):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
