"""Config schema: defaults, YAML loading, error messages with file and dotted key path."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from travmap.config import (
    CameraConfig,
    Config,
    RobotGeometry,
    config_from_dict,
    config_to_yaml,
    load_config,
)
from travmap.errors import ConfigError


def test_defaults_match_the_spec():
    cfg = Config()
    assert cfg.robot.outer_seal_inner_radius_m == 0.36
    assert cfg.robot.outer_seal_outer_radius_m == 0.40
    assert cfg.robot.wheel_circle_radius_m == 0.22
    assert cfg.camera.width_px == 480 and cfg.camera.height_px == 360
    assert cfg.camera.mount_position_m[2] == 0.50 and cfg.camera.pitch_deg == 35.0
    assert cfg.map.resolution_m == 0.005
    assert cfg.server.host == "127.0.0.1"
    assert cfg.adhesion.setpoint_underpressure_pa == 6000.0


def test_derived_chamber_geometry_matches_spec_table():
    geo = RobotGeometry()
    # specs/adhesion_model.md 5.2: A_c 0.0707, A_o 0.0489, total 0.364, centroid 0.264 m.
    assert geo.central_chamber_area_m2 == pytest.approx(0.0707, abs=5e-5)
    assert geo.outer_chamber_area_m2 == pytest.approx(0.0489, abs=5e-5)
    total = geo.central_chamber_area_m2 + 6 * geo.outer_chamber_area_m2
    assert total == pytest.approx(0.364, abs=5e-4)
    assert geo.outer_chamber_centroid_radius_m == pytest.approx(0.264, abs=5e-4)
    wheels = geo.wheel_positions_m
    assert wheels.shape == (3, 2)
    assert wheels[0] == pytest.approx([0.0, 0.22], abs=1e-12)


SHIPPED_CONFIGS = sorted(
    p.name for p in (Path(__file__).resolve().parents[2] / "configs").glob("*.yaml")
)


def test_the_shipped_configs_are_found():
    assert {"default.yaml", "near_field.yaml", "wide_baseline.yaml"} <= set(SHIPPED_CONFIGS)


@pytest.mark.parametrize("name", SHIPPED_CONFIGS)
def test_shipped_configs_load(repo_root, name):
    cfg = load_config(repo_root / "configs" / name)
    assert isinstance(cfg, Config)


def test_the_near_field_config_carries_the_camera_the_studies_measured(repo_root):
    """configs/near_field.yaml's second camera is the preset the sensor study and the mapping
    benchmark measure (so what its header quotes is what it runs); the first stays default."""
    from travmap.config import CameraConfig
    from travmap.config.presets import NEAR_FIELD_CAMERA

    cfg = load_config(repo_root / "configs" / "near_field.yaml")
    front, near = cfg.cameras
    assert near == CameraConfig(**NEAR_FIELD_CAMERA)
    assert front == CameraConfig(name="front")


def test_the_wide_baseline_config_reaches_the_nearest_wall_with_its_stereo_range(repo_root):
    from travmap.sensing.camera import CameraModel

    cfg = load_config(repo_root / "configs" / "wide_baseline.yaml")
    camera = CameraModel(cfg.cameras[0])
    assert cfg.cameras[0].baseline_m == 2 * Config().cameras[0].baseline_m
    assert camera.disparities_needed_px() <= cfg.cameras[0].sgbm_num_disparities


def test_yaml_round_trip_is_lossless():
    cfg = load_config(None)
    again = config_from_dict(yaml.safe_load(config_to_yaml(cfg)))
    assert again == cfg


def test_misspelt_key_names_file_and_dotted_path(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("map:\n  resolutoin_m: 0.01\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert str(path) in msg
    assert "map.resolutoin_m" in msg
    assert "unknown key" in msg


def test_wrong_type_names_path_and_value(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("camera:\n  width_px: wide\nsim:\n  wall:\n    seed: -1\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert "camera.width_px" in msg and "'wide'" in msg
    assert "sim.wall.seed" in msg  # every error is reported, not just the first


def test_cross_field_rule_is_reported(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("adhesion:\n  fz_min_n: 2000\n")
    with pytest.raises(ConfigError, match="adhesion: .*fz_max_n must be larger"):
        load_config(path)


def test_an_sgbm_correction_table_needs_sixteen_sub_pixel_values_or_none():
    with pytest.raises(ConfigError, match="camera.sgbm_subpixel_correction_px.*give 16 values"):
        config_from_dict({"camera": {"sgbm_subpixel_correction_px": [0.1, 0.2, 0.3]}})
    with pytest.raises(ConfigError, match="below 1 px"):
        config_from_dict({"camera": {"sgbm_subpixel_correction_px": [2.0] * 16}})
    with pytest.raises(ConfigError, match="camera.sgbm_correlated_pixels.*at least 1"):
        config_from_dict({"camera": {"sgbm_correlated_pixels": 0.5}})
    assert (
        config_from_dict(
            {"camera": {"sgbm_subpixel_correction_px": []}}
        ).camera.sgbm_subpixel_correction_px
        == ()
    )
    camera = config_from_dict({"camera": {"sgbm_block_size": 7}}).camera
    assert camera.sgbm_correlated_points == 49.0  # null: the matching window's area


def test_chambers_that_do_not_fit_the_seal_are_rejected():
    with pytest.raises(ConfigError, match="robot.*inner_seal_radius_m"):
        config_from_dict({"robot": {"inner_seal_radius_m": 0.35}})
    with pytest.raises(ConfigError, match="separator_width_m"):
        config_from_dict({"robot": {"separator_width_m": 0.5}})


def test_invalid_yaml_names_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("map:\n  size_m: [1,\n")
    with pytest.raises(ConfigError, match=r"broken.yaml:\d+:\d+: invalid YAML"):
        load_config(path)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="nothere.yaml: config file not found"):
        load_config(tmp_path / "nothere.yaml")


def test_top_level_must_be_mapping(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        load_config(path)


def test_georeference_explicit_transform_and_conflicts():
    T = [[1, 0, 0, 5], [0, 0, -1, 6], [0, 1, 0, 7], [0, 0, 0, 1]]
    cfg = config_from_dict({"georeference": {"T_geo_map": T}})
    assert cfg.georeference.transform[0, 3] == 5
    with pytest.raises(ConfigError, match="either T_geo_map or the wall description"):
        config_from_dict({"georeference": {"T_geo_map": T, "wall_inclination_deg": 80}})
    bad = [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    with pytest.raises(ConfigError, match="not a proper rotation"):
        config_from_dict({"georeference": {"T_geo_map": bad}})
    with pytest.raises(ConfigError, match="georeference.crs: .*unknown CRS"):
        config_from_dict({"georeference": {"crs": "EPSG:0"}})


def test_camera_intrinsics_from_fov():
    K = Config().camera.intrinsics
    assert K[1, 1] == pytest.approx(180.0 / math.tan(math.radians(30.0)))
    assert K[0, 2] == pytest.approx(239.5) and K[1, 2] == pytest.approx(179.5)


def test_a_moved_key_is_still_read_with_a_warning_naming_its_new_place():
    route = {"waypoints_m": [[0.0, 0.5], [0.0, 1.5]], "speed_m_s": 0.08}
    with pytest.warns(FutureWarning, match="sim.mission is now mission"):
        old = config_from_dict({"sim": {"mission": route, "renderer": "pybullet"}})
    assert old == config_from_dict({"mission": route, "sim": {"renderer": "pybullet"}})
    with pytest.raises(ConfigError, match="sim.mission moved to mission: give only mission"):
        config_from_dict({"sim": {"mission": route}, "mission": route})


def test_the_smoother_takes_its_noise_from_localization_not_from_the_simulator():
    """A replay of a real recording has no simulator: the pose smoother's noise model comes from
    the localization section (and the prism from the robot), whatever sim.sensors says."""
    from travmap.mapping.poses import SmootherParams

    base = SmootherParams.from_config(config_from_dict({}))
    noisy_sim = config_from_dict(
        {"sim": {"sensors": {"odometry_noise_fraction": 0.5, "fix_noise_m": 0.5}}}
    )
    assert SmootherParams.from_config(noisy_sim) == base
    tuned = config_from_dict(
        {
            "localization": {"odometry_noise_fraction": 0.02, "fix_noise_m": 0.01},
            "robot": {"prism_offset_m": [0.0, 0.1, 0.7]},
        }  # fmt: skip
    )
    params = SmootherParams.from_config(tuned)
    assert params.odometry_fraction == pytest.approx(0.04)  # noise + slip
    assert params.fix_sigma_m == 0.01 and params.prism_offset_m == (0.0, 0.1, 0.7)


def test_every_section_is_its_own_model_and_unknown_keys_are_refused_everywhere():
    for name, field in Config.model_fields.items():
        if name == "cameras":  # a list of sections: its items are checked below
            continue
        section = field.annotation
        assert section.model_config["extra"] == "forbid", name
        with pytest.raises(ConfigError, match=rf"{name}\.not_a_key: unknown key"):
            config_from_dict({name: {"not_a_key": 1}})
    with pytest.raises(ConfigError, match=r"camera\.not_a_key: unknown key"):
        config_from_dict({"camera": {"not_a_key": 1}})
    with pytest.raises(ConfigError, match=r"cameras\.1\.not_a_key: unknown key"):
        config_from_dict({"cameras": [{"name": "a"}, {"name": "b", "not_a_key": 1}]})


def test_camera_is_the_first_of_the_cameras_and_sets_its_keys_on_any_config():
    one = config_from_dict({"camera": {"pitch_deg": 40}})
    assert [c.name for c in one.cameras] == ["front"] and one.camera.pitch_deg == 40
    two = config_from_dict(
        {
            "cameras": [{"name": "far"}, {"name": "near", "baseline_m": 0.018}],
            "camera": {"pitch_deg": 41},
        }  # fmt: skip
    )
    assert [(c.name, c.pitch_deg) for c in two.cameras] == [("far", 41.0), ("near", 35.0)]
    assert two.camera is two.cameras[0] and two.cameras[1].baseline_m == 0.018
    # the dump is a config that reads back the same
    assert config_from_dict(two.model_dump(mode="json")) == two
    # laid over a section built in Python too, never dropped
    built = Config(cameras=(CameraConfig(name="far"),), camera={"pitch_deg": 44})
    assert (built.camera.name, built.camera.pitch_deg) == ("far", 44.0)
    with pytest.raises(ConfigError, match="cameras has none"):
        config_from_dict({"cameras": [], "camera": {"pitch_deg": 44}})
    with pytest.raises(ConfigError, match="a name of its own"):
        config_from_dict({"cameras": [{"name": "a"}, {"name": "a"}]})
    with pytest.raises(ConfigError, match="at least one camera"):
        config_from_dict({"cameras": []})
    with pytest.raises(ConfigError, match=r"cameras\.1\.name"):
        config_from_dict({"cameras": [{}, {"name": "Near Field"}]})


def test_the_seal_wide_rig_is_three_near_pairs_side_by_side_whose_bands_span_the_seal(repo_root):
    """configs/near_rig.yaml carries the rig the studies measure: the near-field pair three
    times, only the mount's y and the frame rate differing, its bands (about 0.26 m wide each)
    together as wide as the seal ring."""
    from travmap.config import CameraConfig
    from travmap.config.presets import NEAR_FIELD_CAMERA, near_field_rig

    cfg = load_config(repo_root / "configs" / "near_rig.yaml")
    front, *rig = cfg.cameras
    assert front == CameraConfig(name="front")
    assert rig == [CameraConfig(**c) for c in near_field_rig()]
    ys = [c.mount_position_m[1] for c in rig]
    assert ys == sorted(ys, reverse=True) and ys[1] == 0.0
    for camera in rig:
        same = CameraConfig(**dict(NEAR_FIELD_CAMERA, name=camera.name,
                                   mount_position_m=camera.mount_position_m,
                                   frame_rate_hz=camera.frame_rate_hz))  # fmt: skip
        assert camera == same
    from travmap.sensing.camera import CameraModel

    seen_y = np.concatenate([CameraModel(c).wall_footprint_m()[:, 1] for c in rig])
    radius_m = cfg.robot.outer_seal_outer_radius_m
    counts, _ = np.histogram(seen_y, np.linspace(-radius_m, radius_m, 81))  # 1 cm strips
    assert counts.min() > 0  # every strip the seal ring passes over is in a near band
    alone = CameraModel(rig[1]).wall_footprint_m()[:, 1]
    assert alone.max() - alone.min() < radius_m  # one pair sees less than half of it
