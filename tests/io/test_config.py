"""Config files, presets and --set overrides: every problem named, all reported together."""

import pytest

from flexmech.errors import ConfigError
from flexmech.io.config import dumps, load_config, parse_override, preset_names, preset_text


def test_presets_are_listed_and_load():
    names = preset_names()
    assert {"cho1995-rotating-beam", "cho1995-rotating-beam-experiment"} <= set(names)
    config = load_config(preset="cho1995-rotating-beam")
    assert config["beam"]["mass_per_length"] == 0.6697 and config["preset"] == "cho1995-rotating-beam"


def test_overrides_are_typed():
    config = load_config(preset="cho1995-rotating-beam",
                         overrides=["discretization.nodes=9", "beam.length=2",
                                    'discretization.method="modes"', "sensors.strain_gauges=[0.5]"])
    assert config["discretization"]["nodes"] == 9
    assert config["beam"]["length"] == 2.0 and isinstance(config["beam"]["length"], float)
    assert config["discretization"]["method"] == "modes"
    assert config["sensors"]["strain_gauges"] == [0.5]
    assert parse_override("design.r=abc") == ("design.r", "abc")


def test_every_problem_is_reported_at_once():
    with pytest.raises(ConfigError) as info:
        load_config(preset="cho1995-rotating-beam",
                    overrides=["beam.lenght=2", "beam.mass_per_length=true", "design.r=nan",
                               "discretization.nodes=[0.0, 1.0]x"])
    problems = info.value.problems
    assert len(problems) == 4
    assert "`beam.lenght` is not a field of a rotating-beam config; did you mean " \
           "'beam.length'?" in problems[0]
    assert "`beam.mass_per_length` must be a number (got True)" in problems[1]
    assert "`design.r` must be finite" in problems[2]


def test_config_file_with_base_preset(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('preset = "cho1995-rotating-beam-experiment"\n[beam]\nlength = 0.8\n')
    config = load_config(config=path, overrides=["hub.inertia=0.001"])
    assert config["beam"]["length"] == 0.8 and config["beam"]["damping"] == 0.0095
    assert config["hub"]["inertia"] == 0.001
    path.write_text('model = "rotating-beam"\n[beam]\nlength = "long"\n')
    with pytest.raises(ConfigError, match=r"`beam.length` must be a number \(got 'long'\)"):
        load_config(config=path)


def test_bad_names_and_files(tmp_path):
    with pytest.raises(ConfigError, match="`preset` must be one of .* did you mean "
                                          "'cho1995-rotating-beam'"):
        load_config(preset="cho1995-rotating-bean")
    with pytest.raises(ConfigError, match="`config` must name an existing TOML file"):
        load_config(config=tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[beam\n")
    with pytest.raises(ConfigError, match="is not valid TOML"):
        load_config(config=bad)
    with pytest.raises(ConfigError, match="must look like path.to.field=value"):
        load_config(preset="cho1995-rotating-beam", overrides=["beam.length"])


def test_dumps_round_trips():
    import tomllib

    config = load_config(preset="cho1995-rotating-beam")
    assert tomllib.loads(dumps(config)) == config
    assert "Table 5.1" in preset_text("cho1995-rotating-beam")
