"""The command line: ``cfr-gym speed`` and the open-loop manoeuvre."""

import json

from cfr_gym.cli import main


def test_speed_json_is_one_object_with_positive_rates(capsys):
    assert main(["speed", "--json", "--quick"]) == 0
    report = json.loads(capsys.readouterr().out)
    names = [r["name"] for r in report["results"]]
    assert any("N=1," in n for n in names) and any("N=1024" in n for n in names)
    assert all(r["rate"] > 0 for r in report["results"])
    units = {r["name"]: r["unit"] for r in report["results"]}
    assert units["CFRParking-v1, single env (gym.make)"] == "env-steps/s"
    assert "CFRPathFollow-v1, vector env N=1024" in units
    assert report["machine"]["cpus"] >= 1


def test_manoeuvre_prints_a_table_of_the_arc(capsys):
    assert main(["manoeuvre", "--duration", "2"]) == 0
    out = capsys.readouterr().out
    lines = [line for line in out.splitlines() if line.startswith("| ")]
    assert lines[0].startswith("| t [s] | x [m]")
    assert len(lines) == 1 + 2  # header and one row a second
