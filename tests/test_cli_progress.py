"""The progress display of long commands (jaxgrow.cli.progress): plain lines when stderr is
not a terminal, and on a terminal a status line with the bar, the g left and the elapsed
time, computed from the lines themselves."""

import io

from jaxgrow.cli.progress import Progress


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_not_a_terminal_gets_the_lines_only():
    out = io.StringIO()
    p = Progress(out, g_range=(1.0, 1.25))
    p("g=1.01000  newton= 4  residual=1.0e-10")
    p("g=1.02000  newton= 4  residual=1.0e-10")
    assert out.getvalue() == ("g=1.01000  newton= 4  residual=1.0e-10\n"
                              "g=1.02000  newton= 4  residual=1.0e-10\n")


def test_growth_run_bar_shows_the_g_left_and_the_elapsed_time():
    out, clock = Terminal(), Clock()
    p = Progress(out, g_range=(1.0, 1.25), clock=clock)
    clock.t = 65.0
    p("g=1.10000  newton= 4  residual=1.0e-10")
    # 0.1 of 0.25 done: 8 of 20 bar cells; 0.15 of g left; 1 min 5 s
    assert p.status() == "[########------------]  g 1.1000 of 1 → 1.25  (0.1500 left)  1:05 elapsed"
    text = out.getvalue()
    assert text.startswith("\r\033[Kg=1.10000") and text.endswith(p.status())
    p.close()
    assert out.getvalue().endswith("\n")


def test_counted_steps_give_k_of_n():
    out, clock = Terminal(), Clock()
    p = Progress(out, clock=clock)
    clock.t = 3725.0
    p("[3/10] ab0.75_gap0: crease-then-detach")
    assert p.status() == "[######--------------]  3 of 10  1:02:05 elapsed"


def test_g_without_a_known_range_is_shown_without_a_bar():
    out = Terminal()
    p = Progress(out, clock=Clock())
    p("[onset] new branch at g=1.150000: ΔE=-1.0e-03")
    assert p.status() == "g 1.1500  0:00 elapsed"
