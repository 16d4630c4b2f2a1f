"""The papers' printed figures that the comparisons are set beside (Boscariol & Richiedei
2023, Tables 1-4; Boscariol & Gasparetto 2016, text)."""

# The papers' printed values: (peak acc, RMS acc, peak jerk, RMS jerk) and
# (transient peak, transient RMS, residual peak, residual peak perturbed) in mm.
PAPER = {
    "crane": {
        "table_a": {"NZV, harmonic": (0.308, 0.123, None, None),
                    "NZV, poly5": (0.214, 0.098, 1.703, 0.562),
                    "ZVD, harmonic": (0.704, 0.253, None, None),
                    "ZVD, poly5": (0.706, 0.341, 20.693, 5.548),
                    "TPBVP, beta=0": (0.334, 0.184, 3.730, 1.064),
                    "TPBVP, beta=20": (0.554, 0.228, 19.226, 3.155),
                    "TPBVP, beta=50": (0.703, 0.283, 25.557, 4.192)},
        "table_s": {"NZV, harmonic": (12.798, 8.005, 0.065, 3.357),
                    "NZV, poly5": (15.843, 9.763, 0.107, 4.996),
                    "ZVD, harmonic": (16.588, 8.919, 0.099, 1.014),
                    "ZVD, poly5": (17.128, 9.219, 0.121, 1.073),
                    "TPBVP, beta=0": (19.557, 10.109, 1.310e-4, 1.317),
                    "TPBVP, beta=20": (13.946, 7.574, 7.045e-4, 1.103),
                    "TPBVP, beta=50": (13.929, 7.239, 9.367e-4, 1.321)},
    },
    "beam": {
        "table_a": {"NZV, harmonic": (3.422, 1.468, None, None),
                    "NZV, poly5": (3.418, 1.216, 54.346, 18.438),
                    "ZVD, harmonic": (11.267, 4.421, None, None),
                    "ZVD, poly5": (12.824, 5.349, 316.739, 107.693),
                    "TPBVP, beta=0": (6.096, 2.653, 513.720, 73.748),
                    "TPBVP, beta=20": (7.361, 2.623, 728.325, 95.465),
                    "TPBVP, beta=50": (8.531, 2.787, 922.528, 117.764)},
        "table_s": {"NZV, harmonic": (38.729, 23.912, 1.271, 10.338),
                    "NZV, poly5": (46.938, 29.309, 1.311, 15.435),
                    "ZVD, harmonic": (58.980, 34.383, 0.455, 2.613),
                    "ZVD, poly5": (66.327, 38.603, 0.134, 2.392),
                    "TPBVP, beta=0": (46.042, 24.822, 0.026, 2.308),
                    "TPBVP, beta=20": (42.741, 23.072, 0.031, 2.335),
                    "TPBVP, beta=50": (40.945, 22.080, 0.036, 2.376)},
    },
    # 2016 paper, text: peak-to-peak residual deflection with k + 30 % (rad)
    "joint": {"p2p_perturbed": {"nominal": 0.056, "robust": 0.0161}},
}
