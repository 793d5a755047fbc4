"""The paper's published performance tables (Herman, Tables 2, 3 and 4), as printed.

Keys follow iqv_metrics.evaluation.metrics.METRIC_KEYS; scenario keys are
"<vehicle>_<trajectory>_<disturbance>" as in config/scenarios.
"""

from __future__ import annotations

from iqv_metrics.evaluation.metrics import METRIC_KEYS

#: The rows of Tables 2 and 3: METRIC_KEYS is their order.
_T2_T3_ROWS = METRIC_KEYS
_COLUMNS = ("linear_const", "linear_var", "cycloid_const", "cycloid_var")

# Table 2, SIRENE (rows as _T2_T3_ROWS, columns as _COLUMNS)
_TABLE_2 = (
    (0.2807, 0.2821, 0.0752, 0.0757),
    (0.0972, 0.1047, 0.0771, 0.0756),
    (0.0287, 0.0262, 0.0155, 0.0128),
    (0.2807, 0.2820, 0.0753, 0.0759),
    (0.0981, 0.1054, 0.0769, 0.0754),
    (5.3909, 9.4245, 1.3491, 1.3603),
    (0.0360, 0.0353, 0.0361, 0.0362),
    (22.817, 21.654, 7.9840, 15.953),
    (6.2126, 5.2778, 4.5685, 4.2121),
    (1.0112, 1.0176, 0.4257, 0.4297),
    (253.92, 253.96, 429.61, 429.61),
)
# Table 3, Kambara
_TABLE_3 = (
    (0.2573, 0.2583, 0.0530, 0.0700),
    (0.1371, 0.1425, 0.0855, 0.0793),
    (0.0518, 0.0516, 0.0302, 0.0223),
    (0.2566, 0.2582, 0.0531, 0.0702),
    (0.1380, 0.1432, 0.0853, 0.0791),
    (6.2570, 6.2901, 1.1692, 1.6046),
    (0.0505, 0.0544, 0.0321, 0.0371),
    (64.652, 74.632, 96.729, 106.75),
    (1.8703, 1.1113, 1.8144, 1.1432),
    (0.9303, 0.9671, 0.3643, 0.3950),
    (19.679, 19.662, 33.637, 33.635),
)


def _table(vehicle: str, rows: tuple[tuple[float, ...], ...]) -> dict[str, dict[str, float]]:
    return {
        f"{vehicle}_{col}": {key: rows[i][j] for i, key in enumerate(_T2_T3_ROWS)} for j, col in enumerate(_COLUMNS)
    }


#: IQV results of Tables 2 (SIRENE) and 3 (Kambara).
IQV_TABLES: dict[str, dict[str, float]] = {**_table("sirene", _TABLE_2), **_table("kambara", _TABLE_3)}

#: CL results of Table 4 (MIAC in the paper's normalised units, see docs/cl_controller.md).
CL_TABLE_4: dict[str, dict[str, float]] = {
    "sirene_linear_current": {
        "MIA_xE": 0.6669,
        "MIA_yE": 0.6032,
        "MIA_psie": 0.4111,
        "MIAC_tu": 0.0117,
        "MIAC_tr": 0.0196,
        "RMS_e": 1.2537,
        "Km": 252.74,
    },
    "kambara_linear_current": {
        "MIA_xE": 0.5464,
        "MIA_yE": 0.4637,
        "MIA_psie": 0.3167,
        "MIAC_tu": 0.3051,
        "MIAC_tr": 0.0117,
        "RMS_e": 0.9804,
        "Km": 16.377,
    },
    "kambara_cycloid_current": {
        "MIA_xE": 0.0953,
        "MIA_yE": 0.2962,
        "MIA_psie": 0.1988,
        "MIAC_tu": 0.3627,
        "MIAC_tr": 0.0246,
        "RMS_e": 0.4147,
        "Km": 24.452,
    },
}
