"""``ltplan vehicles NAME``: the tyre's unmodelled coefficients; ``--export FILE``: a preset's file
to start a new vehicle from."""

from __future__ import annotations

from ltplan.cli import main
from ltplan.tires import preset_tyre_path
from ltplan.vehicle import load_vehicle, preset_path


def run(capsys, *argv):
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def test_vehicle_details_list_the_tyres_unmodelled_coefficients(tmp_path, capsys):
    status, out, _ = run(capsys, "vehicles", "suv")
    assert status == 0 and "Tyre file passenger_car.tir: ltplan models Magic Formula 5.2" in out
    # a tyre file with a coefficient ltplan does not model: it is named
    tir = tmp_path / "odd.tir"
    text = preset_tyre_path("passenger_car").read_text()
    assert "QSX1" not in text
    tir.write_text(text.replace("[LATERAL_COEFFICIENTS]", "[OVERTURNING_COEFFICIENTS]\nQSX1 = 0.05\n"
                                                          "[LATERAL_COEFFICIENTS]"))
    car = tmp_path / "car.toml"
    car.write_text(preset_path("suv").read_text().replace('file = "passenger_car.tir"', 'file = "odd.tir"'))
    status, out, err = run(capsys, "vehicles", car)
    assert status == 0, err
    assert "Tyre file odd.tir:" in out and "QSX1 = 0.05" in out


def test_export_writes_a_byte_copy_and_its_tyre(tmp_path, capsys):
    target = tmp_path / "mine" / "my_suv.toml"
    status, out, err = run(capsys, "vehicles", "suv", "--export", target)
    assert status == 0, err
    assert target.read_bytes() == preset_path("suv").read_bytes()
    assert (target.parent / "passenger_car.tir").read_bytes() == preset_tyre_path("passenger_car").read_bytes()
    assert "Wrote" in out
    # the exported file loads as the same vehicle
    assert load_vehicle(target).mass_kg == load_vehicle("suv").mass_kg


def test_export_bad_uses_are_one_line_errors(tmp_path, capsys):
    for argv, fragment in ((["vehicles", "--export", tmp_path / "x.toml"], "needs a vehicle"),
                           (["vehicles", "suv", "--export", tmp_path / "x.txt"], "must name a .toml file"),
                           (["vehicles", "suv", "--cg-factor", "1.05", "--export", tmp_path / "x.toml"],
                            "--cg-factor")):
        status, _, err = run(capsys, *argv)
        assert status == 2 and len(err.strip().splitlines()) == 1 and fragment in err, err
