"""Training configs: the shipped ones, --set overrides, and one clear error per bad value."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from cildrive.cli.main import main
from cildrive.core.errors import ConfigError
from cildrive.training.config import (
    SHIPPED_CONFIG_DIR,
    Balance,
    Branching,
    Decode,
    ModelConfig,
    Precision,
    TrainConfig,
    load_config,
    shipped_configs,
    to_plain,
)


def test_the_shipped_configs_and_the_paper_values() -> None:
    assert {"cpu", "paper"} <= set(shipped_configs())
    paper = load_config("paper")
    m, o, d = paper.model, paper.optim, paper.data
    assert paper.name == "paper"
    assert (m.backbone, m.branching, m.dropout, m.num_classes) == (
        "inception_resnet_v2", Branching.NETWORKS, 0.5, 30)
    assert (m.input_height, m.input_width, m.max_steer_wheel_deg) == (120, 360, 540.0)
    assert m.decode == Decode.ARGMAX and not m.speed_input and not m.speed_head
    assert (o.lr, o.batch_size, o.epochs, o.schedule) == (1e-5, 128, 30, "constant")
    assert (o.weight_decay, o.label_smoothing, o.grad_clip, o.warmup_steps) == (0, 0, None, 0)
    assert not d.augment and d.balance == Balance.NONE
    cpu = load_config("cpu")
    assert cpu.name == "cpu" and cpu.model.backbone == "test_resnet"
    assert cpu.model.num_classes == 30 and cpu.model.max_steer_wheel_deg == 540.0


def test_defaults_are_the_paper_where_it_speaks() -> None:
    cfg = TrainConfig()
    assert cfg.model.backbone == "inception_resnet_v2" and cfg.model.dropout == 0.5
    assert cfg.optim.lr == 1e-5 and cfg.optim.batch_size == 128 and cfg.optim.epochs == 30


def test_overrides_set_values_of_every_kind() -> None:
    cfg = load_config("cpu", ["optim.lr=3e-4", "model.branching=networks", "train.threads=2",
                              "optim.grad_clip=null", "data.augment=false", "name=mine",
                              "train.precision=fp32", "model.input_width=64"])
    assert cfg.optim.lr == 3e-4 and isinstance(cfg.optim.lr, float)  # "3e-4" is YAML text
    assert cfg.model.branching is Branching.NETWORKS
    assert cfg.train.threads == 2 and cfg.optim.grad_clip is None
    assert cfg.data.augment is False and cfg.name == "mine"
    assert cfg.train.precision is Precision.FP32 and cfg.model.input_width == 64
    # Everything not overridden is the file's.
    base = to_plain(load_config("cpu"))
    got = to_plain(cfg)
    assert got["optim"]["batch_size"] == base["optim"]["batch_size"]
    assert got["model"]["backbone"] == base["model"]["backbone"]


def test_a_config_round_trips_through_plain_values(tmp_path: Path) -> None:
    cfg = load_config("paper", ["optim.epochs=3"])
    assert load_config(cfg.to_dict()) == cfg
    import yaml

    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(cfg.to_dict()), encoding="utf-8")
    assert load_config(path) == cfg


def test_configs_are_frozen_and_keyword_only() -> None:
    cfg = load_config("cpu")
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.model.dropout = 0.1  # type: ignore[misc]
    with pytest.raises(TypeError):
        ModelConfig("resnet18")  # type: ignore[misc]


@pytest.mark.parametrize(("override", "key", "reason"), [
    ("model.bakcbone=resnet18", "model.bakcbone", "unknown key"),
    ("optimizer.lr=1", "optimizer", "unknown key"),
    ("optim.batch_size=lots", "optim.batch_size", "must be an integer"),
    ("optim.batch_size=12.5", "optim.batch_size", "must be an integer"),
    ("optim.lr=fast", "optim.lr", "must be a finite number"),
    ("optim.lr=.inf", "optim.lr", "must be a finite number"),
    ("model.speed_input=3", "model.speed_input", "must be true or false"),
    ("model.branching=forest", "model.branching", "must be one of"),
    ("model.backbone=7", "model.backbone", "must be a string"),
    ("optim.lr=-1", "optim.lr", "must be > 0"),
    ("model.dropout=1.0", "model.dropout", "must be in [0, 1)"),
    ("optim.epochs=0", "optim.epochs", "must be >= 1"),
    ("optim.schedule=linear", "optim.schedule", "must be 'constant' or 'cosine'"),
    ("train.device=tpu", "train.device", "must be auto, cpu or cuda"),
    ("model.input_height=8", "model.input_height", "at least 16 x 16"),
    ("model=3", "model", "must be a mapping"),
])
def test_a_bad_value_names_the_file_and_the_key(override: str, key: str, reason: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config("cpu", [override])
    text = str(err.value)
    assert text.startswith(f"{SHIPPED_CONFIG_DIR / 'cpu.yaml'}: "), text
    assert f": {key}: " in text, text
    assert reason in text, text


def test_a_bad_yaml_file_names_its_path_and_key(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("model:\n  dropout: 0.5\n  heads: 4\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"bad\.yaml: model\.heads: unknown key"):
        load_config(path)
    path.write_text("model: [1, 2\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"bad\.yaml: not valid YAML"):
        load_config(path)
    path.write_text("- 1\n- 2\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"bad\.yaml: the top level must be a mapping"):
        load_config(path)
    with pytest.raises(ConfigError, match=r"no config named 'gpu'.*cpu, .*paper"):
        load_config("gpu")
    with pytest.raises(ConfigError, match=r"expected KEY=VALUE"):
        load_config("cpu", ["optim.lr"])


def test_the_cli_prints_one_line_and_exits_2_on_a_bad_config(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture
                                                              ) -> None:
    out = tmp_path / "run"
    code = main(["train", "--data", str(tmp_path / "never-read.h5"), "--config", "cpu",
                 "--set", "optim.lr=-1", "--out", str(out), "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "optim.lr: must be > 0" in err and "cpu.yaml" in err
    assert not out.exists()  # refused before anything was written
    assert main(["train", "--data", "x.h5", "--config", "nonesuch", "--out", str(out)]) == 2
    assert "no config named 'nonesuch'" in capsys.readouterr().err
    assert main(["bench", "train", "--config", "cpu", "--set", "model.dropout=2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "model.dropout: must be in [0, 1)" in err


def test_docs_training_lists_every_key_with_its_default_and_shipped_values() -> None:
    import re

    import yaml

    text = (Path(__file__).resolve().parents[2] / "docs" / "training.md").read_text(
        encoding="utf-8")
    columns = {"default": TrainConfig().to_dict(), "paper": load_config("paper").to_dict(),
               "cpu": load_config("cpu").to_dict()}
    for section in columns["default"]:
        if section == "name":
            continue
        assert f"### `{section}`" in text, section
        table = text.split(f"### `{section}`", 1)[1].split("###", 1)[0]
        rows = {m[0]: m[1:] for m in re.findall(
            r"^\| `(\w+)` \| `([^`]*)` \| `([^`]*)` \| `([^`]*)` \|", table, flags=re.M)}
        assert set(rows) == set(columns["default"][section]), section
        for key, cells in rows.items():
            for (column, values), cell in zip(columns.items(), cells, strict=True):
                shown, value = yaml.safe_load(cell), values[section][key]
                if isinstance(shown, str) and isinstance(value, float):
                    shown = float(shown)  # YAML reads 1e-5 (no dot) as text
                assert shown == value, (f"docs/training.md, {section}.{key}, column "
                                        f"{column}: {cell}, but the code has {value!r}")
