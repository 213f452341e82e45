"""The package's warnings reach stderr as one line each (the CLI's and every worker's)."""
import warnings

from origami_anim.effects.contact_barrier import ContactWarning
from origami_anim.errors import OrigamiWarning, one_line_warnings


def test_the_package_warnings_print_as_one_line_and_others_as_python_prints_them(monkeypatch, capsys):
    passed_on = []
    monkeypatch.setattr(warnings, "showwarning", lambda message, *rest: passed_on.append(str(message)))
    one_line_warnings()
    one_line_warnings()  # twice: still one wrapper, not two
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.warn(ContactWarning("contact: frame 3 could not be closed"))
        warnings.warn(UserWarning("someone else's"))
    assert capsys.readouterr().err.splitlines() == ["warning: contact: frame 3 could not be closed"]
    assert passed_on == ["someone else's"]  # to the way warnings were shown before
    assert issubclass(ContactWarning, OrigamiWarning)
