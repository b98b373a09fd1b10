"""Reference values from Peter Corke's Robotics Toolbox for Python, for plant/tests/reference.rs.

Usage:  pip install roboticstoolbox-python==1.5.0 && python3 tools/rtb_reference.py > plant/tests/data/rtb_reference.json

The toolbox's Puma560 has six joints and the pedestal (d1 = 0.67183 m). We lock the wrist
(q4 = q5 = q6 = 0, at rest), so the first three torques are those of our three-joint arm with the
lumped link 3, and move the base frame to the shoulder by dropping d1 from positions.
Speeds are kept away from zero (|qd| >= 0.3 rad/s) where the toolbox's Coulomb friction is the
unsmoothed step, so it equals our smoothed one there to 1e-15.
"""
import json

import numpy as np
import roboticstoolbox as rtb

robot = rtb.models.DH.Puma560()
rigid = robot.nofriction(coulomb=True, viscous=True)
for link in rigid.links:
    link.Jm = 0.0
rng = np.random.default_rng(560)
d1 = robot.links[0].d


def six(v):
    return np.concatenate([v, np.zeros(3)])


cases = []
for _ in range(25):
    q = rng.uniform([-2.7, -0.7, -3.8], [2.7, 3.8, 0.7])
    qd = rng.uniform(0.3, 2.0, 3) * rng.choice([-1.0, 1.0], 3)
    qdd = rng.uniform(-5.0, 5.0, 3)
    q6, qd6, qdd6 = six(q), six(qd), six(qdd)
    position = robot.fkine(q6).t - np.array([0.0, 0.0, d1])
    cases.append(
        {
            "q": q.tolist(),
            "qd": qd.tolist(),
            "qdd": qdd.tolist(),
            "tau": robot.rne(q6, qd6, qdd6)[:3].tolist(),
            "tau_rigid": rigid.rne(q6, qd6, qdd6)[:3].tolist(),
            "mass_matrix": robot.inertia(q6)[:3, :3].tolist(),
            "mass_matrix_rigid": rigid.inertia(q6)[:3, :3].tolist(),
            "gravity": robot.gravload(q6)[:3].tolist(),
            "coriolis": (rigid.coriolis(q6, qd6) @ qd6)[:3].tolist(),
            "wrist_position": position.tolist(),
            "jacobian": robot.jacob0(q6)[:3, :3].tolist(),
        }
    )
print(json.dumps({"source": "roboticstoolbox-python " + rtb.__version__ + ", models.DH.Puma560(), wrist locked, d1 removed", "cases": cases}, indent=1))
