"""codegen/predict.py's numbers for configs that switch the prediction's halves off: with both off
nothing is predicted, so the call bound is 0 whatever codegen.sensor_predict_s says (the C then
generates no prediction code, and the reference and manifest.json must say the same)."""

from __future__ import annotations

import pytest

from pneucascade.codegen.predict import prediction
from pneucascade.config import load_config

from conftest import CONFIGS


@pytest.mark.parametrize("pos, y, calls", [(True, True, 50), (True, False, 50), (False, True, 50), (False, False, 0)])
def test_the_call_bound_follows_the_halves(pos, y, calls):
    cfg = load_config(CONFIGS / "paper_rodless.toml",
                      ["codegen.sensor_predict_s=0.05", f"codegen.sensor_predict_position={str(pos).lower()}",
                       f"codegen.sensor_predict_pressure={str(y).lower()}"])
    p = prediction(cfg, 1e-3)   # 0.05 s at the 1 ms call period: 50 calls
    assert (p.pred_n, p.pred_pos, p.pred_y) == (calls, pos, y)
