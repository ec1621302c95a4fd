"""The model generator ``lfd_drake.models.generate`` (numpy only, no pydrake).

Loading the generated files into a plant is tested in tests/systems/test_models.py.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from lfd_drake.models import generate as gen
from lfd_drake.paths import models_dir

#: Files of models/ that are not generated model files.
_NOT_GENERATED = {"package.xml", "__init__.py", "generate.py"}


def test_committed_files_match_generator():
    for rel, text in gen.all_files().items():
        assert (models_dir() / rel).read_text() == text, rel


def test_committed_human_matches_generator():
    committed = (models_dir() / "human" / "human.sdf").read_text()
    assert committed == gen.human_sdf(1.75)


def test_every_committed_model_file_is_generated():
    root = models_dir()
    committed = {p.relative_to(root).as_posix() for p in root.rglob("*")
                 if p.is_file() and p.suffix in (".sdf", ".urdf")}
    assert committed == set(gen.all_files())
    others = {p.relative_to(root).as_posix() for p in root.rglob("*")
              if p.is_file() and p.suffix not in (".sdf", ".urdf")
              and "__pycache__" not in p.parts}
    generators = {o for o in others if o.startswith("gen_") and o.endswith(".py")}
    assert others - generators <= _NOT_GENERATED, others - generators - _NOT_GENERATED


def test_module_entry_writes_the_committed_files(tmp_path):
    res = subprocess.run([sys.executable, "-m", "lfd_drake.models.generate", "--out",
                          str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("wrote ") == len(gen.all_files())
    for rel in gen.all_files():
        assert (tmp_path / rel).read_bytes() == (models_dir() / rel).read_bytes(), rel


def test_generator_imports_neither_pydrake_nor_systems():
    code = ("import sys, lfd_drake.models.generate as g; g.all_files(); "
            "bad = [m for m in sys.modules if m.split('.')[0] == 'pydrake' "
            "or m.startswith('lfd_drake.systems')]; assert not bad, bad[:5]")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("height", [1.0, 1.39, 2.2, float("nan"), "1.7"])
def test_human_sdf_rejects_bad_height(height):
    with pytest.raises(ValueError, match="human height"):
        gen.human_sdf(height)


def test_human_sdf_names_the_model_and_scales_the_mass():
    text = gen.human_sdf(1.62, model_name="human_162cm")
    assert '<model name="human_162cm">' in text
    assert gen.human_body_mass(1.62) == pytest.approx(23.0 * 1.62**2)
    assert f"{gen.human_body_mass(1.62):.3f} kg" in text
    lo, hi = gen.HUMAN_HEIGHT_RANGE
    assert (lo, hi) == (1.40, 2.10)
    # Winter mass fractions of the segments leave a positive remainder for the legs.
    arm = sum(gen.HUMAN_MASS_RATIOS[k] for k in ("upper_arm", "forearm", "hand"))
    assert 0.0 < 1.0 - gen.HUMAN_MASS_RATIOS["head_neck"] - gen.HUMAN_MASS_RATIOS["trunk"] \
        - 2 * arm < 1.0


def test_mass_properties_of_a_box_and_parallel_axis():
    box = gen.Shape("box", (0.2, 0.4, 0.6))
    com, inertia = gen.mass_properties(3.0, [box])
    np.testing.assert_allclose(com, 0.0)
    np.testing.assert_allclose(np.diag(inertia),
                               3.0 / 12 * np.array([0.16 + 0.36, 0.04 + 0.36, 0.04 + 0.16]))
    # Two equal spheres 1 m apart: COM in the middle, I_yy = 2 (0.4 m r^2 + m 0.5^2).
    r = 0.1
    spheres = [gen.Shape("sphere", (r,), (-0.5, 0, 0)), gen.Shape("sphere", (r,), (0.5, 0, 0))]
    com, inertia = gen.mass_properties(2.0, spheres)
    np.testing.assert_allclose(com, 0.0, atol=1e-15)
    assert inertia[1, 1] == pytest.approx(2 * (0.4 * r * r + 0.25))
    assert inertia[0, 0] == pytest.approx(2 * 0.4 * r * r)


def test_rot_rpy_is_z_y_x():
    R = gen.rot_rpy((0.0, 0.0, math.pi / 2))
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    R = gen.rot_rpy((0.3, -0.2, 0.7))
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_number_format_round_trips():
    for x in (0.0, -0.0, 1.0, -1.5, 0.123456789, 1e-10, 12345.6789):
        assert abs(float(gen.f(x)) - x) <= 1e-9
    assert gen.f(-1e-12) == "0"
    assert gen.vec((1.0, 0.5, -2.0)) == "1 0.5 -2"
