"""The one-line refusal check of CLI tests run through click's CliRunner: a non-zero exit, no traceback, no Python
warning, exactly one `Error:` line (the project's rule for a failure a user can cause)."""

from __future__ import annotations

from typing import Any


def one_error(res: Any) -> str:
    """The refusal's one `Error:` line of a CliRunner result (asserts the rest)."""
    assert res.exit_code not in (0, None), res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)  # no traceback
    assert "Traceback" not in res.output and "RuntimeWarning" not in res.output, res.output
    errors = [ln for ln in res.output.splitlines() if ln.startswith("Error:")]
    assert len(errors) == 1, res.output
    return errors[0]
