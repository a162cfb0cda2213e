"""The FMU bank takes only networks its player can play (no silent mis-play of improved networks)."""

import pytest

from gait_controller.training.bankbuild import BankBuildError, BankConfig
from hexgait.cli import main


def test_improved_mode_bank_is_refused_with_the_reason():
    with pytest.raises(BankBuildError, match="whole-step input with winner-take-all"):
        BankConfig(mode="improved")


def test_paper_mode_bank_config_is_accepted():
    assert BankConfig(mode="paper").mode == "paper"


def test_build_cli_reports_the_refusal_cleanly(tmp_path, capsys):
    assert main(["build", "--mode", "improved", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "cannot be packed into the FMU bank" in err and "Traceback" not in err
