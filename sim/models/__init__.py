"""Control tables and physical figures of the servo models the simulator can play.

``get_model(name)`` accepts a model name as the head file writes it ("XM430-W350-T"), a
short alias ("XM430"), or a model number ("1020"); case does not matter.
"""

from __future__ import annotations

from sim.models import xl330_m288, xl430_w250, xm430_w350
from sim.models.spec import ServoModel

MODELS: tuple[ServoModel, ...] = (xl430_w250.MODEL, xm430_w350.MODEL, xl330_m288.MODEL)

_BY_KEY: dict[str, ServoModel] = {}
for _model in MODELS:
    for _key in (_model.name, str(_model.model_number), *_model.aliases):
        _BY_KEY[_key.upper()] = _model


def get_model(name: str | int | ServoModel) -> ServoModel:
    """The model called ``name``; ValueError naming the input and the known models."""
    if isinstance(name, ServoModel):
        return name
    try:
        return _BY_KEY[str(name).strip().upper()]
    except KeyError:
        known = ", ".join(m.name for m in MODELS)
        raise ValueError(
            f"unknown servo model {name!r}; the simulator knows {known} "
            "(or their short names XL430, XM430, XL330, or model numbers)"
        ) from None


def model_names() -> tuple[str, ...]:
    """The full names of every simulated model."""
    return tuple(m.name for m in MODELS)


__all__ = ["MODELS", "ServoModel", "get_model", "model_names"]
