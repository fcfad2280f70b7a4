"""Generated serial-chain URDFs for the scaling benchmark.

``chain_urdf(n)`` returns the text of a fixed-base serial arm with ``n`` revolute joints whose
axes alternate z, y, z, y, ... . The chain is 1.2 m long and weighs 6 kg whatever n, split into
n equal links, so every size is a plausible arm:

* link i: a solid cylinder along the local z axis, length l = 1.2/n m, radius 0.04 m,
  mass m = 6/n kg, centre of mass at l/2, inertia about the COM
  ixx = iyy = m (3 r² + l²)/12, izz = m r²/2 (satisfies the triangle inequality);
* joint i: revolute, at the tip of link i-1 (z offset l), limits ±π, effort 200 N m.

``write_chain(n, directory)`` writes it as ``chain<n>.urdf`` and returns the path, which
``arbitrary_time.load_robot(path)`` loads like any URDF. Run this file to write the sizes used
by ``bench_scaling.py`` into a temporary directory and print their paths.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

SIZES = (2, 7, 14, 28)
LENGTH = 1.2  # [m] total
MASS = 6.0  # [kg] total
RADIUS = 0.04  # [m]


def chain_urdf(n: int) -> str:
    """URDF text of an n-joint serial chain (see the module docstring)."""
    if n < 1:
        raise ValueError("a chain needs at least one joint")
    ln, m, r = LENGTH / n, MASS / n, RADIUS
    ixx = m * (3 * r * r + ln * ln) / 12.0
    izz = m * r * r / 2.0
    parts = [f'<?xml version="1.0"?>\n<robot name="chain{n}">\n  <link name="base"/>\n']
    for i in range(1, n + 1):
        parts.append(
            f'  <link name="link{i}">\n'
            f'    <inertial>\n'
            f'      <origin xyz="0 0 {ln / 2:.17g}" rpy="0 0 0"/>\n'
            f'      <mass value="{m:.17g}"/>\n'
            f'      <inertia ixx="{ixx:.17g}" ixy="0" ixz="0" iyy="{ixx:.17g}" iyz="0" '
            f'izz="{izz:.17g}"/>\n'
            f'    </inertial>\n'
            f'  </link>\n')
    for i in range(1, n + 1):
        parent = "base" if i == 1 else f"link{i - 1}"
        z = 0.0 if i == 1 else ln
        axis = "0 0 1" if i % 2 == 1 else "0 1 0"
        parts.append(
            f'  <joint name="joint{i}" type="revolute">\n'
            f'    <parent link="{parent}"/>\n'
            f'    <child link="link{i}"/>\n'
            f'    <origin xyz="0 0 {z:.17g}" rpy="0 0 0"/>\n'
            f'    <axis xyz="{axis}"/>\n'
            f'    <limit lower="-3.14159" upper="3.14159" effort="200" velocity="10"/>\n'
            f'  </joint>\n')
    parts.append(
        f'  <link name="tool"/>\n'
        f'  <joint name="tool_joint" type="fixed">\n'
        f'    <parent link="link{n}"/>\n'
        f'    <child link="tool"/>\n'
        f'    <origin xyz="0 0 {ln:.17g}" rpy="0 0 0"/>\n'
        f'  </joint>\n'
        f'</robot>\n')
    return "".join(parts)


def write_chain(n: int, directory: str | Path) -> Path:
    """Write ``chain<n>.urdf`` into ``directory``; returns its path."""
    path = Path(directory) / f"chain{n}.urdf"
    path.write_text(chain_urdf(n))
    return path


def main(argv: list[str]) -> int:
    directory = Path(argv[0]) if argv else Path(tempfile.mkdtemp(prefix="atc-chains-"))
    directory.mkdir(parents=True, exist_ok=True)
    for n in SIZES:
        print(write_chain(n, directory))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
