"""rerun's web viewer served on 127.0.0.1 for a live run or a recording (see :mod:`bridges.web.server`)."""

from bridges.web.server import DEFAULT_WEB_PORT, WebViewer, WebViewerError

__all__ = ["DEFAULT_WEB_PORT", "WebViewer", "WebViewerError"]
