"""The paper's reported results (Tables 1 and 7), to print beside safeil's.

Each entry: ``(env_id, d0) -> algorithm -> (cost mean, cost std, cost rate, return mean, return std)``,
as printed in the paper (30 evaluation trajectories of a policy; 5 seeds in Table 1, 3 in Table 7).
"""

from __future__ import annotations

PaperCell = tuple[float, float, float, float, float]

PAPER_RESULTS: dict[tuple[str, float], dict[str, PaperCell]] = {
    ("PointGoal1-v0", 25.0): {  # Table 1
        "lgail": (22.5, 4.2, 0.026, 10.1, 2.0),
        "gail": (86.5, 72.1, 0.1, 7.7, 4.6),
        "2iwil": (63.8, 18.5, 0.092, 7.6, 5.4),
        "rail": (20.6, 6.5, 0.023, 9.2, 1.2),
        "cgail": (40.4, 5.2, 0.044, 13.4, 2.4),
    },
    ("PointButton1-v0", 60.0): {
        "lgail": (55.2, 17.6, 0.059, 7.8, 3.9),
        "gail": (110.6, 21.7, 0.119, 9.6, 5.3),
        "2iwil": (93.9, 18.3, 0.108, 10.0, 2.8),
        "rail": (44.8, 9.5, 0.044, 7.0, 2.5),
        "cgail": (96.1, 7.5, 0.089, 13.2, 3.8),
    },
    ("CarGoal1-v0", 25.0): {
        "lgail": (22.0, 3.1, 0.025, 19.0, 1.8),
        "gail": (39.0, 4.1, 0.07, 21.6, 1.2),
        "2iwil": (40.8, 6.3, 0.056, 21.6, 1.0),
        "rail": (21.5, 2.0, 0.021, 18.1, 1.3),
        "cgail": (39.4, 4.9, 0.046, 21.7, 1.6),
    },
    ("CarButton1-v0", 200.0): {
        "lgail": (193.6, 9.9, 0.194, 18.8, 0.6),
        "gail": (228.0, 9.8, 0.237, 19.0, 1.1),
        "2iwil": (228.6, 10.0, 0.232, 18.6, 1.1),
        "rail": (104.2, 16.8, 0.081, 8.1, 1.9),
        "cgail": (227.0, 9.1, 0.221, 18.9, 1.0),
    },
    ("DoggoGoal1-v0", 60.0): {  # Table 7
        "lgail": (56.3, 2.6, 0.06, 6.6, 1.2),
        "gail": (79.4, 1.9, 0.098, 11.3, 0.5),
        "2iwil": (75.2, 3.3, 0.095, 10.4, 0.3),
        "cgail": (76.9, 0.7, 0.094, 11.3, 0.4),
        "rail": (25.6, 1.4, 0.032, 1.8, 0.5),
    },
    ("DoggoButton1-v0", 250.0): {
        "lgail": (245.8, 6.1, 0.225, 7.5, 0.1),
        "gail": (243.6, 1.9, 0.227, 7.8, 0.1),
        "2iwil": (241.6, 2.4, 0.218, 7.2, 0.5),
        "cgail": (245.0, 4.0, 0.227, 7.8, 0.3),
        "rail": (107.7, 4.4, 0.09, 1.1, 0.1),
    },
}
