"""The box search is warm-started from the previous sample; that may change its cost, never u."""
import numpy as np
import pytest

from planners.filters import avsc as K
from planners.filters import JerkBounds, JerkFilter


def cold_jerk(T, b, state, ref):
    """u of (1.9) from the state alone (no history), via the same controller with an empty cache."""
    x, v, a = state
    r, rd, rdd = ref
    y, yd, ydd = x - r, v - rd, a - rdd
    z1 = y / T**3 + yd / T**2 + ydd / (3 * T)
    z2 = yd / T**2 + ydd / (2 * T)
    z3 = ydd / T
    return K.avsc(z1, z2, z3, (b.v_max - rd) / T**2 - rdd / (2 * T), (b.v_min - rd) / T**2 - rdd / (2 * T),
                  -rdd / T, (b.a_max - rdd) / T, (b.a_min - rdd) / T, K.zhat2(b.a_max / T, b.j_min),
                  K.zhat2(b.a_min / T, b.j_max), b.j_min, b.j_max, K.ALL_SURFACES, np.zeros(3))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_warm_start_gives_the_cold_start_jerk(seed):
    rng = np.random.default_rng(seed)
    T = 0.005
    for _ in range(4):
        vmax = rng.uniform(0.3, 3.0)
        b = JerkBounds(-vmax * rng.uniform(0.1, 3), vmax, -rng.uniform(0.3, 5), rng.uniform(0.3, 5),
                       -rng.uniform(1, 60), rng.uniform(1, 60))
        f = JerkFilter(T, b)
        target = rng.uniform(-2, 2)
        for i in range(1500):
            if i % 500 == 0:
                target = rng.uniform(-2, 2)
            state = f.state
            f.step(target, 0.0, 0.0)
            u_cold = cold_jerk(T, b, state, (target, 0.0, 0.0))
            # state rounding aside (the filter keeps low words), the jerks agree
            assert f.jerk == pytest.approx(u_cold, rel=1e-6, abs=1e-6 * max(b.j_max, -b.j_min)), i
