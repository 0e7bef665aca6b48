"""``hovercraft-mc feasibility``: the margins of a circle as JSON."""

import json

from hovercraft_jax.cli import main


def test_feasibility_json(capsys):
    assert main(["feasibility", "--radius", "0.8", "--speed", "0.5", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["d_feasible"] and 0 < res["d_feasibility_margin"] < 0.05
    assert main(["feasibility", "--radius", "0.5", "--speed", "0.5", "--json"]) == 0
    assert not json.loads(capsys.readouterr().out)["d_feasible"]
