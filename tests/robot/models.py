"""Small robots written by the tests: every joint kind pinocchio builds from a URDF."""

from __future__ import annotations

from pathlib import Path

import yaml

from tests.conftest import ROOT

_LINK = """  <link name="{n}">
    <inertial><origin xyz="0 0 0.1"/><mass value="{m}"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
"""
_JOINT = """  <joint name="{n}" type="{t}">
    <parent link="{p}"/><child link="{c}"/><origin xyz="{o}"/><axis xyz="{a}"/>
    {lim}
  </joint>
"""


def toy_urdf(path: Path) -> Path:
    """A 5-joint chain: revolute ``j1`` (z), continuous ``j2`` (y), prismatic ``j3``
    (x), revolute ``j4`` (y), continuous ``wheel`` (z, to lock), and a ``tool``
    frame at the tip."""
    joints = [("j1", "revolute", "z", "0 0 0.1", "-2.0 2.0"),
              ("j2", "continuous", "y", "0 0 0.3", None),
              ("j3", "prismatic", "x", "0 0 0.3", "-0.1 0.2"),
              ("j4", "revolute", "y", "0.1 0 0.2", "-1.5 1.5"),
              ("wheel", "continuous", "z", "0 0 0.2", None)]
    links = ["base"] + [f"l{i}" for i in range(1, 6)]
    text = '<?xml version="1.0"?>\n<robot name="toy">\n'
    for i, n in enumerate(links):
        text += _LINK.format(n=n, m=1.0 if i else 5.0)
    axes = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}
    for i, (n, t, a, o, lim) in enumerate(joints):
        if lim is None:
            lim_xml = '<limit effort="10" velocity="2.0"/>'
        else:
            lo, hi = lim.split()
            lim_xml = f'<limit lower="{lo}" upper="{hi}" effort="10" velocity="2.0"/>'
        text += _JOINT.format(n=n, t=t, p=links[i], c=links[i + 1], o=o, a=axes[a],
                              lim=lim_xml)
    text += ('  <link name="tool_link"/>\n  <joint name="tool" type="fixed">\n'
             '    <parent link="l5"/><child link="tool_link"/><origin xyz="0 0 0.1"/>\n'
             '  </joint>\n</robot>\n')
    path.write_text(text)
    return path


def toy_yaml(tmp_path: Path, **changes: object) -> Path:
    """A robot description of :func:`toy_urdf` (``wheel`` locked), with changes."""
    urdf = toy_urdf(tmp_path / "toy.urdf")
    cfg: dict = {
        "name": "toy", "urdf": {"file": urdf.name},
        "controlled_joints": ["j1", "j2", "j3", "j4"], "ee_frame": "tool_link",
        "locked_pose": {"wheel": 0.7},
        "reference_posture": {"j1": 0.3, "j2": 2.5, "j3": 0.05, "j4": -0.4},
        "collision": {"l2": [{"a": [0, 0, 0], "b": [0, 0, 0.3], "radius": 0.05}],
                      "l4": [{"a": [0, 0, 0], "b": [0, 0, 0.2], "radius": 0.04}]},
    }
    cfg.update(changes)
    p = tmp_path / "toy.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def robot_file(name: str) -> Path:
    return ROOT / "robots" / name
