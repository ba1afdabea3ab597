"""The ``pmfc`` command line (pmfc.cli) without OpenSim."""

from __future__ import annotations

import sys

import pytest

from pmfc.cli import build_parser, main


def test_help_and_version(capsys):
    assert main(["--help"]) == 0
    assert "import-osim" in capsys.readouterr().out
    assert main(["--version"]) == 0
    assert "pmfc" in capsys.readouterr().out
    assert main(["import-osim", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--hand-marker" in out and "-o OUT.json" in out


def test_usage_errors_return_2(capsys):
    assert main([]) == 2
    assert main(["no-such-command"]) == 2
    assert main(["import-osim"]) == 2  # FILE.osim is required
    capsys.readouterr()


def test_parser_has_one_subcommand_per_registrar():
    parser = build_parser()
    args = parser.parse_args(["import-osim", "x.osim", "-o", "y.json", "--hand-marker", "m"])
    assert args.command == "import-osim" and args.hand_marker == "m"
    assert str(args.osim) == "x.osim" and str(args.output) == "y.json"
    assert callable(args.func)


def test_missing_opensim_gives_install_hint(monkeypatch, tmp_path, capsys):
    osim_file = tmp_path / "m.osim"
    osim_file.write_text("<OpenSimDocument/>")
    monkeypatch.setitem(sys.modules, "opensim", None)  # makes `import opensim` fail
    from pmfc.io import opensim as po

    with pytest.raises(ImportError, match=r"pip install 'pmfc\[opensim\]'"):
        po.load(osim_file)
    assert main(["import-osim", str(osim_file)]) == 1
    assert "pmfc[opensim]" in capsys.readouterr().err


def test_missing_file_is_reported(tmp_path, capsys):
    pytest.importorskip("opensim", reason="reaching the file check needs the 'opensim' package")
    assert main(["import-osim", str(tmp_path / "absent.osim")]) == 1
    assert "absent.osim" in capsys.readouterr().err
