"""The network cost table runs for the shipped network and for a configuration given by overrides."""

from __future__ import annotations

from benchmarks.model_profile import main, profile


def test_a_wider_configuration_is_profiled_with_more_parameters():
    shipped = profile("light", threads=1, frames=3)
    wider = profile("light", threads=1, frames=3, overrides=("model.backbone_width=24", "model.neck_channels=48"))
    assert wider["parameters"] > shipped["parameters"]
    assert shipped["fps"] > 0 and wider["update_p95_ms"] > 0


def test_the_table_names_the_overrides(capsys):
    assert main(["--configs", "light", "--frames", "2", "--threads", "1", "--config", "model.head_channels=48"]) == 0
    out = capsys.readouterr().out
    assert "| light |" in out and "model.head_channels=48" in out
