"""prtbake's log lines in Python: every line the CLI prints on stderr goes to the ``prtbake``
logger of :mod:`logging` (info or warning), with the JSON fields of ``prtbake --json`` as
``record.prtbake`` (``event``, ``message`` and the fields), and to the ``log`` callback of the
call, if one was given, as that same dict."""

from __future__ import annotations

import json
import logging
from typing import Any, Callable, Optional

logger = logging.getLogger("prtbake")


def emit(level: str, event: str, message: str, fields: str,
         callback: Optional[Callable[[dict], Any]]) -> None:
    """Forwards one log line (called by the extension, in the calling thread)."""
    rec = {"level": level, "event": event, "message": message}
    extra = json.loads(fields)
    if isinstance(extra, dict):
        rec.update({k: v for k, v in extra.items() if k not in rec})
    lvl = logging.WARNING if level == "warning" else logging.INFO
    logger.log(lvl, "%s", message, extra={"prtbake": rec})
    if callback is not None:
        callback(rec)
