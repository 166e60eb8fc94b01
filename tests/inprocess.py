"""``invoke``: run the ``diffsph`` command line in-process, as the tests of the verbs do."""
from __future__ import annotations

import contextlib
import io

from diffsph import cli


def invoke(*argv):
    """``diffsph ARGV...`` in this process: ``(exit code, stdout text, stderr text)``; arguments are str()-ed."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()
