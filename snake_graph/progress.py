r"""
Progress of long work: a live status line on a terminal, plain lines in logs and CI.

On a terminal :meth:`Progress.status` rewrites one line in place; on anything else (a pipe, a log
file, CI) it prints a plain line, at most one per ``plain_period`` seconds, so that a log stays
short.  :meth:`Progress.line` always prints a line of its own (a stage reached):

    >>> import io
    >>> out = io.StringIO()
    >>> progress = Progress(out, clock=iter([0.0, 0.5, 2.5]).__next__)
    >>> progress.status('t = 0.0 s')
    >>> progress.status('t = 0.5 s')            # within plain_period of the last: left out
    >>> progress.status('t = 2.5 s')
    >>> progress.line('stopped')
    >>> print(out.getvalue(), end='')
    t = 0.0 s
    t = 2.5 s
    stopped

On a terminal every status rewrites the line (carriage return, erase to the end of the line):

    >>> out = io.StringIO()
    >>> progress = Progress(out, live=True)
    >>> progress.status('t = 0.0 s'); progress.status('t = 0.5 s'); progress.line('stopped')
    >>> out.getvalue()
    '\r\x1b[Kt = 0.0 s\r\x1b[Kt = 0.5 s\r\x1b[Kstopped\n'
"""
import sys
import time

#: carriage return + ANSI "erase to the end of the line"
_REWRITE = '\r\x1b[K'


class Progress:
    """A status line on ``stream`` (default stdout), live when ``stream`` is a terminal."""

    def __init__(self, stream=None, live=None, plain_period=2.0, clock=time.monotonic):
        self.stream = sys.stdout if stream is None else stream
        self.live = self.stream.isatty() if live is None else live
        self.plain_period = plain_period
        self.clock = clock
        self._open = False              # a live status line is on screen without its newline
        self._last_plain = None

    def status(self, text, force=False):
        """Show ``text`` as the current status; ``force``: a plain line even within the period."""
        if self.live:
            self.stream.write(_REWRITE + text)
            self._open = True
        else:
            now = self.clock()
            if not force and self._last_plain is not None and \
                    now - self._last_plain < self.plain_period:
                return
            self._last_plain = now
            self.stream.write(text + '\n')
        self.stream.flush()

    def line(self, text):
        """Print ``text`` as a line that stays (the live status line is replaced by it)."""
        self.stream.write((_REWRITE if self._open else '') + text + '\n')
        self._open = False
        self.stream.flush()

    def close(self):
        """End the live status line (before anything else is printed, e.g. an error on stderr)."""
        if self._open:
            self.stream.write('\n')
            self.stream.flush()
            self._open = False
