"""Fast to start: the package and `--version` load neither numba nor scipy, and every public name
still resolves (each loaded on first use)."""
import subprocess
import sys

import origami_anim


def test_import_and_version_load_neither_numba_nor_scipy():
    code = ("import sys, origami_anim, origami_anim.cli; "
            "heavy = sorted({m.split('.')[0] for m in sys.modules} & {'numba', 'scipy', 'pydantic', 'OpenGL', 'moderngl', 'PIL'}); "
            "print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    version = subprocess.run([sys.executable, "-m", "origami_anim", "--version"], capture_output=True, text=True)
    assert version.returncode == 0 and origami_anim.__version__ in version.stdout


def test_every_public_name_resolves():
    for name in origami_anim.__all__:
        assert getattr(origami_anim, name) is not None, name
    assert set(origami_anim.__all__) <= set(dir(origami_anim))


def test_interpolate_stays_the_function_when_its_module_is_imported():
    import origami_anim.interpolation

    assert callable(origami_anim.interpolate) and origami_anim.interpolate is origami_anim.interpolation.interpolate
