"""irslc: integrated radar sensing, location and communication for 6G.

Implements "Joint Radar Sensing, Location, and Communication Resources Optimization in 6G
Network" as fixed by ``docs/model.md``: the sensing echo model, location estimation
(Algorithm 1, MUSIC, TLS-ESPRIT, the Cramér–Rao bound) and the joint subcarrier and power
allocation (Algorithms 2–4, RACA1–3, a Lagrange dual bound).

Examples
--------
>>> import irslc
>>> s = irslc.Scenario.paper()  # the paper's Section V cell
>>> s.n_tx, s.n_rx, s.n_carriers
(8, 8, 128)
>>> trial = irslc.draw_trial(s, 7)  # a seed, a SeedSequence or a Generator
>>> irslc.simulate_echo(s, trial, 7).y.shape  # (N_c, M, N_R)
(10, 10, 8)
>>> g = irslc.link_gains(s, trial)  # SINR per watt on each of the N subcarriers
>>> sweep = irslc.minimize_energy(g.sinr_com, g.sinr_rad, c_min=s.c_min_bits,
...                               i_min=s.i_min_bits, p_max=s.p_max_w)  # Algorithm 4
>>> bool(sweep.best.feasible), sweep.best.gamma.shape
(True, (128,))
"""

from irslc._core import InvalidInputError
from irslc._core import __version__ as __version__
from irslc._util import InvalidTypeError
from irslc.allocation import (
    Allocation,
    DualBound,
    Raca,
    Sweep,
    allocate,
    dual_bound,
    minimize_energy,
    raca,
)
from irslc.bound import Bound, crlb
from irslc.echo import Echo, simulate_echo, simulate_echoes, transmit_block
from irslc.gains import LinkGains, link_gains
from irslc.localization import Location, LocationBatch, draw_prior, locate, locate_batch
from irslc.planning import Plan, plan_allocation
from irslc.scenario import Scenario
from irslc.study import Study
from irslc.tracking import Track, Tracker, track
from irslc.trajectory import Trajectory, draw_trajectory
from irslc.trial import Trial, draw_trial, draw_trials

__all__ = [
    "Allocation",
    "Bound",
    "DualBound",
    "Location",
    "LocationBatch",
    "Raca",
    "Sweep",
    "allocate",
    "crlb",
    "draw_prior",
    "dual_bound",
    "locate",
    "locate_batch",
    "minimize_energy",
    "Plan",
    "plan_allocation",
    "raca",
    "Echo",
    "InvalidInputError",
    "InvalidTypeError",
    "LinkGains",
    "Scenario",
    "Study",
    "Track",
    "Tracker",
    "Trajectory",
    "draw_trajectory",
    "track",
    "Trial",
    "draw_trial",
    "draw_trials",
    "link_gains",
    "simulate_echo",
    "simulate_echoes",
    "transmit_block",
]
