"""hil_plant.shipped: the source tree's configs/ and dbc/ first, then the install prefixes."""

from __future__ import annotations

import site
import sys
from pathlib import Path

import pytest

from hil_plant import shipped
from hil_plant.bus.dbc import default_dbc_path
from hil_plant.config import config_dir, resolve_config
from hil_plant.errors import ConfigError, DbcError

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def installed_only(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> tuple[Path, Path]:
    """No source tree; sys.prefix and site.USER_BASE in tmp_path, both empty."""
    prefix, user = tmp_path / "prefix", tmp_path / "user"
    monkeypatch.setattr(shipped, "source_root", lambda: None)
    monkeypatch.setattr(sys, "prefix", str(prefix))
    monkeypatch.setattr(site, "USER_BASE", str(user))
    return prefix, user


def test_a_checkout_uses_its_own_folders() -> None:
    assert shipped.source_root() == ROOT
    assert config_dir() == ROOT / "configs"
    assert default_dbc_path() == ROOT / "dbc" / "hil_plant.dbc"
    assert resolve_config("hst") == ROOT / "configs" / "hst_dasgupta2006.yaml"


def test_the_prefix_comes_before_the_user_base(installed_only: tuple[Path, Path]) -> None:
    prefix, user = installed_only
    for base in (user, prefix):
        (base / "share" / "hil_plant" / "configs").mkdir(parents=True)
    assert config_dir() == prefix / "share" / "hil_plant" / "configs"
    (prefix / "share" / "hil_plant" / "configs").rmdir()
    assert config_dir() == user / "share" / "hil_plant" / "configs"  # pip install --user
    assert (
        resolve_config("cylinder") == user / "share" / "hil_plant" / "configs" / "cylinder_festo_tp511.yaml"
    )


def test_nothing_found_is_an_input_error_naming_where_it_looked(installed_only: tuple[Path, Path]) -> None:
    prefix, user = installed_only
    with pytest.raises(ConfigError) as config_err:
        resolve_config("hst")
    assert config_err.value.where == "configs"
    assert config_err.value.what.startswith("shipped folder not found (looked in ")
    assert str(prefix / "share" / "hil_plant" / "configs") in config_err.value.what
    assert str(user / "share" / "hil_plant" / "configs") in config_err.value.what
    with pytest.raises(DbcError, match=r"^dbc: shipped folder not found"):
        default_dbc_path()


def test_a_path_is_taken_as_given_without_looking(installed_only: tuple[Path, Path]) -> None:
    assert resolve_config("my/plant.yaml") == Path("my/plant.yaml")


def test_unknown_kind() -> None:
    with pytest.raises(ValueError, match="unknown shipped folder"):
        shipped.candidate_dirs("data")  # type: ignore[arg-type]
