"""Python values of any shape through the binding: config overrides (nested dicts,
lists, numpy scalars and arrays, None, bytes, complex), ``Config.replace``, a run and
``set_beacon``. The property: a ConfigError, ValueError, TypeError, OverflowError or
SetupError, never pyo3's PanicException (a BaseException, which no ``except Exception``
catches) or a crash. Uses atheris (``pip install atheris``), from the project's folder:

    python fuzz/binding.py -max_total_time=300

Only the Python side is instrumented, so this finds little by coverage: it is random
testing of the conversions, which is what found the panic of docs/testing.md, "Fuzzing".
"""

import sys

import atheris

with atheris.instrument_imports():
    import numpy as np

    import xsycon_env as xs

#: Keys of the model and tables, a few dotted, one unknown.
KEYS = [
    "world_width",
    "num_carriers",
    "kappa",
    "max_ticks",
    "diffusion",
    "reward",
    "observation",
    "map",
    "beacons",
    "wind",
    "battery",
    "failures",
    "hotspots",
    "sensing",
    "env",
    "hazard",
    "initial_des",
    "tie_noise",
    "bogus",
    "reward.team",
]
SUB = [
    "rows",
    "bounded",
    "repeat",
    "placed",
    "speed",
    "x",
    "y",
    "strength",
    "scale",
    "turns",
    "team",
    "work",
    "stations",
    "bumps",
    "noise",
]


def value(fdp, depth=0):
    k = fdp.ConsumeIntInRange(0, 14)
    if k == 0:
        return fdp.ConsumeInt(9)
    if k == 1:
        return fdp.ConsumeFloat()
    if k == 2:
        return fdp.ConsumeUnicodeNoSurrogates(8)
    if k == 3:
        return fdp.ConsumeBool()
    if k == 4:
        return None
    if k == 5:
        return np.float32(fdp.ConsumeFloat())
    if k == 6:
        return np.int64(fdp.ConsumeIntInRange(-(2**63), 2**63 - 1))
    if k == 7:
        return np.array([fdp.ConsumeIntInRange(0, 5) for _ in range(fdp.ConsumeIntInRange(0, 3))])
    if k == 8:
        return 1 + 2j
    if k == 9:
        return b"bytes"
    if k == 10 and depth < 3:
        return [value(fdp, depth + 1) for _ in range(fdp.ConsumeIntInRange(0, 3))]
    if k == 11 and depth < 3:
        return {fdp.PickValueInList(SUB): value(fdp, depth + 1) for _ in range(fdp.ConsumeIntInRange(0, 3))}
    if k == 12:
        return (1, 2)
    if k == 13:
        return fdp.ConsumeIntInRange(0, 40)
    return float("nan")


def TestOneInput(data):
    fdp = atheris.FuzzedDataProvider(data)
    over = {"world_width": 12, "world_height": 12, "num_carriers": 4}
    for _ in range(fdp.ConsumeIntInRange(0, 5)):
        over[fdp.PickValueInList(KEYS)] = value(fdp)
    try:
        cfg = xs.Config.load(None, over)
    except (xs.ConfigError, ValueError, TypeError, OverflowError, OSError, MemoryError, xs.SetupError):
        return
    try:
        cfg.replace(**{fdp.PickValueInList(KEYS): value(fdp)})
    except (xs.ConfigError, ValueError, TypeError, OverflowError, OSError):
        pass
    try:
        sim = xs.Simulation(cfg, seed=fdp.ConsumeIntInRange(0, 2**64 - 1))
        sim.step(fdp.ConsumeIntInRange(0, 5))
        sim.set_beacon(value(fdp), value(fdp), value(fdp))
    except (xs.ConfigError, ValueError, TypeError, OverflowError, xs.SetupError):
        pass


atheris.Setup(sys.argv, TestOneInput)
atheris.Fuzz()
