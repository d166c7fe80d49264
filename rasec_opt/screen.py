"""Outlier screening of readings: re-probe what contradicts the map, leave out what stays alone.

A bad contact (a slip, a lost contact, a stuck or spiking sensor) gives a
reading that is simply wrong. The planner screens every reading, in softness
orientation (soft is high) against the level h and the half-contrast
c = median |y − h| of the readings in the map, or half the distance between
the medians of the readings above and below h if larger and each side has 3
readings (robust to a good
share of them being wrong; it scales with the readings, so positive affine
maps of the readings change nothing):

1. *Suspect at once* — the reading is a spike (|y − h| > ``spike`` · c and
   beyond the 5-95 % range of the readings so far by more than that range, or it is the first
   reading off a flat record), or it lies more than ``k_noise``
   noise-σ from both classes' typical readings (the medians of the readings
   above and below h, trimmed of in-between ones; σ the pooled median absolute
   deviation from them, at least ``noise_floor`` · c): beyond them by more
   than ``beyond_margin`` · c as well ("off the class values"), or between
   them ("ambiguous"). An in-between reading is what an edge gives (a partial
   contact), so the record judges it (:meth:`Screen.between_trust`): used when
   more in-between readings were shown genuine (a re-probe repeated one within the noise) than wrong
   (outvoted, left out, or amid one confident class), re-probed when more were
   shown wrong; when even, re-probed once the sensor has shown
   ``doubt_after`` faults (readings outvoted by their re-probes or left out as
   beyond the classes) or when it lies more than ``midpoint_noise`` noise-σ from
   the classes' midpoint (a probe centred on an edge reads half one tissue, half
   the other; a genuine partial contact off the midpoint costs one re-probe, whose
   agreement then makes the record trust in-between readings), and not when it
   lies between a soft and a hard reading within ``edge_mm`` and at the
   classes' midpoint (an edge explains it: ``edge_needs_midpoint``; off the
   midpoint it is re-probed there too, as a wrong value inside the readings'
   range usually is); or the map confidently predicted
   the other class at that point (the GP mean at least ``confident`` · c on
   the other side of h, with a posterior std at most ``sigma`` · √k(0)). From
   a sensor whose readings never repeat exactly (a noisy, unquantised record),
   a reading equal to the previous one or exactly 0 is suspect too (a stuck
   sensor, a lost contact). A zero, stuck or in-between suspect that the map
   already settles — the GP confidently reads the same class there
   (``settled``, ``settle_sigma``) — is used at once: pressing again could
   not change the map. Otherwise the
   suspect is not used; the planner's next proposal is a *re-probe*: the stay
   move, the probe pressed again at the same point (no travel, no rotation:
   always within every hard limit and budget). Two readings that agree (same
   side of h, within ``agree`` · c) are both used, unless the suspect is in
   between and a re-probe that is not suspect itself reads a class value that
   does not repeat it within the noise (a partial contact pressed again repeats
   its value: the in-between one was wrong, and is outvoted); a re-probe that is not
   suspect itself outvotes a suspect it disagrees with; otherwise a third
   reading decides (the median of the plain readings, or of all when none is).
   Agreeing readings, or a plain one that outvoted a suspect, are *confirmed*;
   a lone median of suspect readings is not.
2. *Left out later* — an unconfirmed reading in the map that lies beyond the
   class values of the record (the map's readings and these) by more than
   ``beyond`` noise-σ (once each class has ``min_class``
   readings) is left out: a spike let in before the record could tell it. It
   is taken back if the class values come to include it. A single reading
   whose leave-one-out prediction from the others (exact GP formulas)
   confidently contradicts it (``loo_confident``, ``loo_sigma``) is left out
   too, and taken back if later readings stop contradicting it. A confirmed
   reading is never left out.
3. *Down-weighting* (``downweight`` > 0; off by default) — a reading used
   although it lies between the class values by more than ``k_noise`` noise-σ
   gets ``downweight`` × (its distance to the nearer class value)² of extra GP
   noise variance instead of the model's σ_n² alone.

A level taken from the readings (``level = "adaptive"``, their mid-range) is
*unsettled* while they show one tissue only (:func:`contrast_shown`): the level
then lies inside that tissue's noise and c is the noise, so every judgement
against them would be a judgement of noise. Until the readings show two classes
only a spike (beyond the record by ``unsettled_span`` times its span), a stuck
or a zero reading is suspect, a re-probe's vote is judged against the level and
half-contrast of the record with the point's readings in it, and rules 2 and 3
wait. Verdicts made against a level that was unsettled, or against less than
half of today's c, are revisited (:class:`~rasec_opt.screened.ReprobeScreen`).
A given level is always settled. The first readings, told before anything could
judge them, are judged later: once the map's other readings show two tissues,
an unconfirmed one that lies alone beyond them by more than ``early_span`` times
their range (:meth:`Screen.lone_extreme`) is left out while it does, since a
spike there would be half the adaptive level. No tissue reads beyond both.

Nothing is lost: every reading is recorded and saved; only the map ignores
the left-out ones. Only the readings and the GP are read, never a phantom.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gp import GridGP
from .screen_values import (
    class_values,
    contrast_shown,
    half_contrast,
    loo_prediction,
    never_repeats,
)

__all__ = ["OUTLIER_MODES", "Screen", "Told", "class_values", "contacts_can_fail", "contrast_shown",
           "half_contrast", "loo_prediction", "never_repeats"]

#: the planner's ``outliers`` setting: screen readings ("reprobe") or take every reading as it is ("off")
OUTLIER_MODES = ("reprobe", "off")


def contacts_can_fail(outliers: str) -> bool:
    """What an ``outliers`` setting means for a solver: any setting but ``"off"`` says that a
    contact can fail, so a reading may be wrong (the one place this meaning is written)."""
    return outliers != "off"


@dataclass(frozen=True)
class Told:
    """What the record says around a new reading, for :meth:`Screen.suspect`: ``last`` the previous
    reading (at another point; None: none), ``told`` every reading told so far in order (None: the
    map's), ``faults`` the readings found wrong so far and ``trust`` the in-between record
    (:meth:`Screen.between_trust`; None: unknown), ``settled`` the level is settled."""

    last: float | None = None
    told: np.ndarray | None = None
    faults: int | None = None
    trust: int | None = None
    settled: bool = True


@dataclass(frozen=True)
class Screen:
    """Thresholds of the screen (module docstring); c is the half-contrast, k(0) the prior variance."""

    spike: float = 3.0
    mid: float = 0.6
    confident: float = 0.6
    sigma: float = 0.7
    agree: float = 0.6
    loo_confident: float = 0.6
    loo_sigma: float = 0.5
    edge_mm: float = 8.0
    min_readings: int = 3
    k_noise: float = 3.0
    noise_floor: float = 0.1
    min_class: int = 5
    settled: float = 0.5
    settle_sigma: float = 0.7
    beyond: float = 6.0
    downweight: float = 0.0
    doubt_after: int = 1
    beyond_margin: float = 0.5
    settle_ratio: float = 10.0
    midpoint_noise: float = 3.0
    unsettled_span: float = 2.0
    edge_needs_midpoint: bool = True
    early_span: float = 1.0
    same_point_mm: float = 0.5

    def same_point(self, a: np.ndarray, b: np.ndarray, spacing_mm: float | None = None) -> bool:
        """Two tells are one point pressed again: less than ``same_point_mm`` apart, and less than
        half the grid's ``spacing_mm`` when given (neighbouring grid points stay two points). A
        robot told to stay reports where it is, which is rarely the same float twice (its
        repeatability, its encoders); a probe's footprint is millimetres across."""
        tol = self.same_point_mm if spacing_mm is None else min(self.same_point_mm, 0.5 * spacing_mm)
        return bool(np.hypot(a[0] - b[0], a[1] - b[1]) < tol)

    def level_settled(self, y: np.ndarray, h: float) -> bool:
        """A level taken from the readings is settled once they show two classes about it
        (:func:`contrast_shown`, ``settle_ratio``); before that only a spike, a stuck or a zero
        reading is judged (a given level is always settled)."""
        return contrast_shown(y, h, self.settle_ratio, self.min_class)

    def lone_extreme(self, y: float, rest: np.ndarray) -> bool:
        """``y`` lies beyond the range of the readings ``rest``, which show two tissues
        (:func:`contrast_shown` about their mid-range, at least ``min_class`` readings, two on
        each side), by more than ``early_span`` times that range: a value beyond both tissues
        that no other reading shares, which the readings' mid-range (an adaptive level) would
        make half the level. While ``rest`` shows one tissue nothing is judged: a reading of the
        other tissue and a spike look alike until the other tissue shows. Scale-free."""
        rest = np.asarray(rest, dtype=float)
        lo, hi = float(np.min(rest)), float(np.max(rest))
        gap = max(lo - y, y - hi)
        h = 0.5 * (lo + hi)
        n_soft = int(np.sum(rest >= h))
        if gap <= 0 or min(n_soft, len(rest) - n_soft) < 2 \
                or not contrast_shown(rest, h, self.settle_ratio, self.min_class):
            return False   # one tissue (or one and an edge reading) so far: nothing to judge by
        return gap > self.early_span * (hi - lo)

    def readings_agree(self, a: float, b: float, h: float, c: float) -> bool:
        """Two readings of one point agree: within ``agree`` · c, and on the same side of h or
        both within ``mid`` · c of it (the test :meth:`resolve` applies to two readings)."""
        return abs(a - b) <= self.agree * max(c, 1e-12) and ((a - h) * (b - h) >= 0
                                                             or max(abs(a - h), abs(b - h)) < self.mid * c)

    def suspect(self, gp: GridGP, x: np.ndarray, y: float, h: float, record: Told | None = None) -> str | None:
        """Why the new reading ``y`` at ``x`` should be re-probed before it is used, or None.

        ``record`` (:class:`Told`): ``last`` is the previous reading (at another point), for the
        stuck-sensor check; ``told`` every reading told so far, in order (default: the map's). A suspect the
        map already settles — the map confidently reads the same class there — is used as
        it is: pressing again could not change the map (only for zero, stuck and in-between
        readings: a value beyond the class values moves the GP mean by its size).

        In-between readings are judged by the record: ``trust`` is how many in-between
        readings it has shown genuine minus how many wrong (:meth:`between_trust`). Above 0
        they are used; below 0 they are re-probed even at an edge; at 0 they are re-probed
        away from an edge once the sensor has shown ``faults`` ≥ ``doubt_after`` (None: both
        unknown, doubt as at 0 with faults), or when they lie off the classes' midpoint
        (:meth:`off_midpoint`) — at an edge too with ``edge_needs_midpoint``: a probe centred
        on an edge reads the midpoint, and a genuine partial contact off it costs one re-probe,
        whose agreement then makes the record trust in-between readings.

        ``settled`` False (a level taken from readings that show one class only,
        :meth:`level_settled`): only a spike — beyond the record by ``unsettled_span`` times its span,
        since a few readings of one tissue tell little of its noise — a stuck or a zero reading is
        suspect; there are no classes yet to be in between, beyond or contradicted.
        """
        r = Told() if record is None else record
        trust, faults = r.trust, r.faults
        Y = gp.y
        if len(Y) < 2:
            return None
        c = half_contrast(Y, h)
        why = self._why(gp, x, y, h, c, r.last, r.told, r.settled)
        if why in ("ambiguous", "ambiguous at an edge"):
            # an in-between reading is what an edge gives: doubted by what the record has shown
            t = 0 if trust is None else trust
            doubt = faults is None or faults >= self.doubt_after
            # a value off the classes' midpoint is not what a centred edge probe gives
            off_mid = self.off_midpoint(y, Y, h)
            if self.edge_needs_midpoint:  # an edge explains an in-between reading only at the classes' midpoint
                at_edge = why == "ambiguous at an edge" and not off_mid
                why = None if t > 0 or (t == 0 and (at_edge or (not doubt and not off_mid))) else "ambiguous"
            else:
                doubt = doubt or (why == "ambiguous" and off_mid)
                why = None if t > 0 or (t == 0 and (why != "ambiguous" or not doubt)) else "ambiguous"
        if why not in ("zero", "stuck", "ambiguous") or c <= 0:
            return why  # a value beyond the class values is never harmless: its size moves the GP mean
        mu, sd = gp.predict(x[None, :])
        if (y - h) * (mu[0] - h) > 0 and abs(mu[0] - h) >= self.settled * c \
                and sd[0] <= self.settle_sigma * np.sqrt(gp.k0):
            return None
        return why

    def _why(self, gp: GridGP, x: np.ndarray, y: float, h: float, c: float, last: float | None,
             told: np.ndarray | None, settled: bool = True) -> str | None:
        Y = gp.y
        if (y == last or y == 0.0) and never_repeats(Y if told is None else told, self.min_readings):
            # a sensor whose readings never repeat: an exact repeat or an exact zero is a stuck or lost contact
            return "stuck" if y == last else "zero"
        if c <= 0:  # a flat record so far: the first different reading is checked once
            return None if y == h else "off the record"
        lo, hi = np.quantile(Y, [0.05, 0.95])
        span = max(float(hi - lo), c) * (1.0 if settled else self.unsettled_span)
        far = self.spike * c
        if len(Y) >= self.min_readings and abs(y - h) > far and not lo - span <= y <= hi + span:
            return "spike"  # far from the level and beyond the record by its span (a one-class record's c is noise)
        if len(Y) < self.min_readings or not settled:
            return None
        where = self.place(y, Y, h)
        if where == "off":
            return "off the class values"
        if where == "between" and not self.at_an_edge(gp, x, h):
            return "ambiguous"
        mu, sd = gp.predict(x[None, :])
        if (y - h) * (mu[0] - h) < 0 and abs(mu[0] - h) >= self.confident * c and sd[0] <= self.sigma * np.sqrt(gp.k0):
            return "contradicts the map"
        return "ambiguous at an edge" if where == "between" else None

    def place(self, y: float, Y: np.ndarray, h: float) -> str | None:
        """Where the reading ``y`` lies against the class values of the readings ``Y``: "between"
        them by more than ``k_noise`` noise-σ (before each class has ``min_class`` readings:
        within ``mid`` · c of h), "off" beyond them by more than that and ``beyond_margin`` · c,
        or None (a plain reading of a class)."""
        c = half_contrast(Y, h)
        cls = class_values(Y, h, self.min_class)
        if cls is None:
            return "between" if abs(y - h) < self.mid * c else None
        lam, gam, sn = cls
        d = min(abs(y - lam), abs(y - gam))
        if d <= self.k_noise * max(sn, self.noise_floor * c):
            return None
        if min(lam, gam) < y < max(lam, gam):
            return "between"
        return "off" if d > self.beyond_margin * c else None

    def unrepeated_between(self, a: float, b: float, Y: np.ndarray, h: float) -> bool:
        """``a`` lies between the class values of the readings ``Y`` (:meth:`place`), ``b``, a
        second reading of its point, is a class value (``place`` None) and does not repeat it
        within the noise (:meth:`repeats`). A partial contact pressed again reads the same
        value, so ``a`` was wrong, however near ``b`` it lies."""
        return (self.place(a, Y, h) == "between" and self.place(b, Y, h) is None
                and not self.repeats(a, b, Y, h))

    def repeats(self, a: float, b: float, Y: np.ndarray, h: float) -> bool:
        """Two readings of one point are the same value: their difference is within ``k_noise``
        times its own noise, √2 σ (σ of the readings ``Y`` as in :meth:`place`; before each class
        has ``min_class`` readings, within ``agree`` · c). What a genuine partial contact pressed
        again gives."""
        c = half_contrast(Y, h)
        cls = class_values(Y, h, self.min_class)
        if cls is None:
            return abs(a - b) <= self.agree * max(c, 1e-12)
        return abs(a - b) <= self.k_noise * np.sqrt(2.0) * max(cls[2], self.noise_floor * c)

    def off_midpoint(self, y: float, Y: np.ndarray, h: float) -> bool:
        """``y`` lies more than ``midpoint_noise`` noise-σ from the midpoint of the class values
        of ``Y`` (σ as in :meth:`place`): not the value a probe centred on an edge gives (half
        one tissue, half the other). False before each class has ``min_class`` readings, or with
        ``midpoint_noise`` = 0 (off)."""
        if not self.midpoint_noise:
            return False
        cls = class_values(Y, h, self.min_class)
        if cls is None:
            return False
        lam, gam, sn = cls
        return abs(y - 0.5 * (lam + gam)) > self.midpoint_noise * max(sn, self.noise_floor * half_contrast(Y, h))

    def between_trust(self, gp: GridGP, h: float, rows: np.ndarray, status: list[str],
                      confirmed: list[bool]) -> int:
        """How many in-between readings the record shows genuine, minus how many it shows wrong.

        ``rows`` the row in ``gp`` of each in-between reading (first readings of their points,
        as told; -1 if not in the map), ``status`` and ``confirmed`` the screen's verdicts on
        them. Genuine: confirmed by a re-probe that repeated it (:meth:`repeats`). Wrong: outvoted by its re-probe or
        left out, or in the map where its leave-one-out prediction is confidently one class
        (``loo_confident``, ``loo_sigma``): an in-between reading amid one class is not an
        edge's. Readings neither shows yet do not count.
        """
        if not len(rows):
            return 0
        mu = sd = None
        c = half_contrast(gp.y, h)
        score = 0
        for r, st, ok in zip(rows, status, confirmed):
            if st in ("rejected", "alone", "beyond"):
                score -= 1
            elif st == "map" and ok:
                score += 1
            elif st == "map" and r >= 0 and gp.n >= max(self.min_readings, 5) and c > 0:
                if mu is None:
                    mu, sd = loo_prediction(gp)
                if abs(mu[r] - h) >= self.loo_confident * c and sd[r] <= self.loo_sigma * np.sqrt(gp.k0):
                    score -= 1
        return score

    def at_an_edge(self, gp: GridGP, x: np.ndarray, h: float) -> bool:
        """x lies between a soft and a hard reading within ``edge_mm`` (seen from x, at least
        120° apart): an in-between reading is what an edge gives there."""
        D = gp.X - x
        d = np.sqrt((D * D).sum(axis=1))
        near = (d <= self.edge_mm) & (d > 0)
        soft = gp.y >= h
        S, H = D[near & soft], D[near & ~soft]
        if not len(S) or not len(H):
            return False
        S = S / np.linalg.norm(S, axis=1, keepdims=True)
        H = H / np.linalg.norm(H, axis=1, keepdims=True)
        return bool((S @ H.T).min() <= -0.5)

    def resolve(self, values: list[float], h: float, c: float, plain: list[bool],
                Y: np.ndarray | None = None) -> list[bool] | None:
        """Which readings of one point to use (True), or None: probe again.

        ``plain[i]``: reading i would not have been suspect on its own (the first never is).
        Two readings that agree are both used (a real feature; also two in-between readings
        either side of h: an edge) — unless the second repeats the first exactly (a stuck
        sensor), or the suspect lies between the class values of the map's readings ``Y`` and a
        plain re-probe reads a class value that does not repeat it within the noise
        (:meth:`unrepeated_between`): a partial contact pressed again reads the same value, so
        only the re-probe is used (without ``Y``, as while the level is unsettled, both are).
        A plain re-probe that disagrees with the suspect outvotes it (the map sides with it).
        From three readings on, only the plain ones vote (the median of them and those close
        to it are used); with none plain, all vote but exact repeats.
        """
        v = np.asarray(values, dtype=float)
        tol = self.agree * max(c, 1e-12)
        if len(v) == 2:
            same = self.readings_agree(float(v[0]), float(v[1]), h, c)
            if same and not (v[1] == v[0] and not plain[1]):
                if Y is not None and plain[1] and self.unrepeated_between(float(v[0]), float(v[1]), Y, h):
                    return [False, True]
                return [True, True]
            return [False, True] if plain[1] else None
        ok = np.asarray(plain, dtype=bool)
        if not ok.any():  # nothing plain: all readings vote, an exact repeat of the one before does not
            ok = np.r_[True, v[1:] != v[:-1]]
        m = float(np.median(v[ok]))
        use = ok & (np.abs(v - m) <= tol) & ((v - h) * (m - h) >= 0)
        if not use.any():
            use = ok & (v == v[ok][np.argmin(np.abs(v[ok] - m))])
        return use.tolist()

    def extra_noise_var(self, y: float, Y: np.ndarray, h: float) -> float:
        """Extra GP noise variance for a reading used although it lies between the class values
        by more than ``k_noise`` noise-σ (an edge, or a wrong value the screen let through):
        ``downweight`` × its distance to the nearer class value, squared (0: no down-weighting)."""
        if not self.downweight:
            return 0.0
        cls = class_values(Y, h, self.min_class)
        if cls is None:
            return 0.0
        lam, gam, sn = cls
        d = min(abs(y - lam), abs(y - gam))
        if not min(lam, gam) < y < max(lam, gam) or d <= self.k_noise * max(sn, self.noise_floor * half_contrast(Y, h)):
            return 0.0
        return self.downweight * d * d

    def beyond_classes(self, y: np.ndarray, Y: np.ndarray, h: float) -> np.ndarray:
        """Which of the readings ``y`` lie beyond the class values of the readings ``Y`` by more
        than ``beyond`` noise-σ (σ as in the suspect rule):
        values no two-class tissue gives (a spike let in before the record could tell). None
        before each class has ``min_class`` readings."""
        y = np.asarray(y, dtype=float)
        c = half_contrast(Y, h)
        if len(Y) < self.min_class or c <= 0:
            return np.zeros(len(y), dtype=bool)
        cls = class_values(Y, h, self.min_class)
        if cls is None:  # no class values yet: a record of in-between readings (an edge) has a tiny c
            return np.zeros(len(y), dtype=bool)
        lam, gam, sn = cls
        tol = self.beyond * max(sn, self.noise_floor * c)
        return (y > max(lam, gam) + tol) | (y < min(lam, gam) - tol)

    def loo_outliers(self, gp: GridGP, h: float, confirmed: np.ndarray) -> np.ndarray:
        """Indices (into gp's probes) of unconfirmed readings their neighbours confidently contradict."""
        if gp.n < max(self.min_readings, 5):
            return np.zeros(0, dtype=int)
        c = half_contrast(gp.y, h)
        if c <= 0:
            return np.zeros(0, dtype=int)
        mu, sd = loo_prediction(gp)
        y = gp.y
        bad = ((y - h) * (mu - h) < 0) & (np.abs(mu - h) >= self.loo_confident * c) \
            & (sd <= self.loo_sigma * np.sqrt(gp.k0)) & ~confirmed
        idx = np.flatnonzero(bad)
        return idx[np.argsort(-np.abs(mu[idx] - h), kind="stable")]
