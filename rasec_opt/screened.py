"""The planner's screen object: which told readings the map uses.

A planner holds one screen object, made by its sensor
(:meth:`~rasec_opt.sensor.Sensor.new_screen`). :class:`PlainScreen` (``outliers
= "off"``) puts every reading into the map as it is; it is also the protocol a
new sensor model's screen follows (``tell``, ``reprobe_reason``, ``doubtful``,
``left_out``, ``mark_probed``, ``snapshot``/``restore``, ``flush``).
:class:`ReprobeScreen` (``outliers = "reprobe"``) keeps the bookkeeping of the
outlier rules of :mod:`rasec_opt.screen`: a suspect reading waits for its
re-probe, readings outvoted by their re-probes are rejected, single readings
their neighbours contradict are left out of the map (and taken back once they
are no longer contradicted), and at an adaptive level an early reading alone
beyond the others waits until it no longer is.

A screen sees the planner only through its map view
(:class:`~rasec_opt.planner_map.PlannerMap`): the GP, the level (softness
orientation), the workspace and the grid. Readings reach it in softness
orientation (soft is high).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from .screen import Screen, Told, half_contrast

__all__ = ["PlainScreen", "ReprobeScreen"]


class PlainScreen:
    """Every reading goes into the map as it is told (``outliers = "off"``): the screen protocol."""

    def __init__(self, view: Any):
        self.view = view

    @property
    def gp(self) -> Any:
        """The map's GP."""
        return self.view.gp

    @property
    def reprobe_reason(self) -> str | None:
        """Why the next probe should press the last point again (None: no re-probe is due)."""
        return None

    @property
    def left_out(self) -> np.ndarray:
        """Indices of the told readings the map does not use now."""
        return np.zeros(0, dtype=int)

    def doubtful(self) -> np.ndarray | None:
        """Per reading in the map: the screen cannot vouch for its value (None: it vouches for all)."""
        return None

    def tell(self, x: np.ndarray, v: float) -> str:
        """Take reading ``v`` (softness orientation) at ``x`` into the map; the verdict ('' if plain)."""
        self.gp.add(x, v)  # raises GPNumericalError before changing the GP
        return ""

    def mark_probed(self, probed: np.ndarray, index: int | None) -> None:
        """Update the solvers' ``probed`` mask (N,) in place after a tell at grid ``index`` (or None)."""
        if index is not None:
            probed[index] = True

    def snapshot(self) -> Any:
        """What a tell may change here (None: a failed tell changes nothing)."""
        return None

    def restore(self, snap: Any) -> None:
        """Put back what :meth:`snapshot` took."""

    def flush(self) -> bool:
        """Use a reading whose re-probe will not come (the end of a recorded session); True if any."""
        return False


class ReprobeScreen(PlainScreen):
    """The screening records of a planner under ``outliers = "reprobe"`` (see the module docstring).

    Per told reading, in order: ``obs_x``, ``obs_v`` (softness orientation), ``status``
    (map | suspect | rejected | alone | beyond | early, see :meth:`tell`), ``confirmed``
    (re-probed and agreed: never left out), ``plain`` (not suspect on its own when told),
    ``between``/``between_c``, ``unsettled_vote``/``vote_c`` and ``early`` (see the methods);
    ``suspect`` the readings of the point being re-probed and ``suspect_why`` why.
    """

    _RECORDS = ("obs_x", "obs_v", "status", "confirmed", "plain", "suspect", "suspect_why", "between",
                "unsettled_vote", "vote_c", "between_c", "early", "extra_var")

    def __init__(self, view: Any, rules: Screen | None = None):
        super().__init__(view)
        self.rules = Screen() if rules is None else rules
        self.obs_x: list[np.ndarray] = []
        self.obs_v: list[float] = []
        self.status: list[str] = []
        self.confirmed: list[bool] = []
        self.plain: list[bool] = []
        self.suspect: list[int] = []
        self.suspect_why = ""
        self.between: list[bool] = []         # the first reading of its point, in between the classes when told
        self.unsettled_vote: list[bool] = []  # rejected by a vote made while the level was unsettled
        self.vote_c: list[float | None] = []  # rejected by a vote at an adaptive level: the half-contrast it used
        self.between_c: list[float | None] = []  # flagged in between at an adaptive level: the half-contrast then
        self.early: list[bool] = []           # told while the map held fewer than min_readings readings
        self.extra_var: dict[int, float] = {}  # extra noise variance of the readings the map down-weights

    @property
    def reprobe_reason(self) -> str | None:
        """Why the next probe presses the last point again: the suspect reading's reason (None: none)."""
        return self.suspect_why if self.suspect else None

    @property
    def left_out(self) -> np.ndarray:
        """Indices of the told readings the map does not use now (see the ``outliers`` option)."""
        return np.flatnonzero([st != "map" for st in self.status])

    def _settled(self, h: float) -> bool:
        """The level is settled: a given level always, one taken from the readings once the map's
        readings show two classes about it (Screen.level_settled)."""
        return not self.view.adaptive or self.rules.level_settled(self.gp.y, h)

    def _flagged_between(self) -> list[int]:
        """The told readings flagged in between whose flag still holds: one set against less than
        half today's half-contrast was set against a level that has moved since."""
        c = half_contrast(self.gp.y, self.view.level_soft())
        bc = self.between_c
        return [j for j, b in enumerate(self.between) if b and (bc[j] is None or bc[j] >= 0.5 * c)]

    def trust(self) -> int:
        """In-between readings the record shows genuine minus those it shows wrong (Screen.between_trust)."""
        idx = self._flagged_between()
        if not idx:
            return 0
        row = np.cumsum([st == "map" for st in self.status]) - 1
        rows = np.asarray([row[j] if self.status[j] == "map" else -1 for j in idx])
        h = self.view.level_soft()
        self.view.sync_prior(h)
        status = ["pending" if self.unsettled_vote[j] else self.status[j] for j in idx]
        return self.rules.between_trust(self.gp, h, rows, status, [self._repeated_between(j) for j in idx])

    def _repeated_between(self, j: int) -> bool:
        """In-between reading j is confirmed by a re-probe of its point that read the same value,
        within the sensor's noise (:meth:`~rasec_opt.screen.Screen.repeats`): a partial contact
        repeats. A re-probe that agrees only loosely (within ``agree`` · c) agrees with a wrong
        in-between value near a class as well: it shows the point's class, not that the
        sensor's in-between readings are genuine."""
        if not self.confirmed[j]:
            return False
        x, v = self.obs_x[j], self.obs_v[j]
        h = self.view.level_soft()
        return any(k != j and self.status[k] == "map" and self._same_point(self.obs_x[k], x)
                   and self.rules.repeats(v, self.obs_v[k], self.gp.y, h) for k in range(len(self.status)))

    def doubtful(self) -> np.ndarray:
        """Per reading in the map (in its order): the screen cannot vouch for its value. That is
        a reading that lay between the classes when it was told and that no re-probe confirmed,
        as long as the record does not show in-between readings genuine (:meth:`_trust` ≤ 0): a
        wrong value inside the readings' range looks like a partial contact, and only the record
        tells which a sensor gives. Judged when told, not against today's class values: a class
        value that wrong readings have pulled outwards (a saturated sensor) would make the
        class's own readings look in between. The band models read a doubtful in-between
        reading as no class (:attr:`StepState.doubtful`)."""
        use = [j for j, st in enumerate(self.status) if st == "map"]
        if self.trust() > 0:
            return np.zeros(len(use), dtype=bool)
        flagged = set(self._flagged_between())
        return np.asarray([j in flagged and not self.confirmed[j] for j in use], dtype=bool)

    def faults(self) -> int:
        """Readings the screen has found wrong so far: outvoted by their re-probes, or beyond
        the class values of the map."""
        return sum(st in ("rejected", "beyond") and not u for st, u in zip(self.status, self.unsettled_vote))

    def _same_point(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Two tells are one point pressed again (:meth:`~rasec_opt.screen.Screen.same_point`)."""
        return self.rules.same_point(a, b, self.view.workspace.spacing_mm)

    def mark_probed(self, probed: np.ndarray, index: int | None) -> None:
        """The solvers' ``probed`` mask (N,), set in place: grid points with a reading in the map,
        or waiting for a re-probe, at the grid point or as one point with it (:meth:`_same_point`:
        a robot lands a little off). A point whose readings are all left out counts as unprobed
        again, so that a solver that covers the patch by the map's points (``gp.X``) and skips
        probed points sees one picture of it."""
        probed[:] = False
        for j, st in enumerate(self.status):
            if st in ("map", "suspect"):
                x = self.obs_x[j]
                i = self.view.workspace.nearest_index(x)
                if self._same_point(x, self.view.grid[i]):
                    probed[i] = True

    def _rebuild_map(self) -> None:
        use = np.asarray([st == "map" for st in self.status], dtype=bool)
        X = np.asarray(self.obs_x, dtype=float).reshape(-1, 2)[use]
        extra = self.extra_var
        e = [extra.get(j, 0.0) for j in np.flatnonzero(use)]
        self.gp.reset_data(X, np.asarray(self.obs_v, dtype=float)[use], e if any(e) else None)

    def _map_add(self, j: int, x: np.ndarray, v: float) -> None:
        """Put reading j into the map, down-weighted if it lies between the class values."""
        h = self.view.level_soft()
        e = self.rules.extra_noise_var(v, self.gp.y, h)
        if e:
            self.extra_var[j] = e
        else:
            self.extra_var.pop(j, None)
        self.gp.add(x, v, e)

    def snapshot(self) -> tuple:
        """Everything a screened tell changes (the per-reading records, the pending re-probe,
        the map's data), so that a tell that fails half-way leaves the planner as it was."""
        records = {k: copy.copy(getattr(self, k)) for k in self._RECORDS}
        gp = self.gp
        return records, gp.n, gp.X.copy(), gp.y.copy(), gp.extra_noise_var.copy()

    def restore(self, snap: tuple) -> None:
        """Put back what :meth:`snapshot` took."""
        records, n, X, y, e = snap
        for k, v in records.items():
            setattr(self, k, v)
        if self.gp.n != n or not (np.array_equal(self.gp.X, X) and np.array_equal(self.gp.y, y)):
            self.gp.reset_data(X, y, e if e.any() else None)

    def tell(self, x: np.ndarray, v: float) -> str:
        """Screen one reading (softness orientation) into the map; returns the verdict ('' if plain).

        Status of each reading: "map" (used), "suspect" (waiting for its
        re-probe), "rejected" (outvoted by its re-probes), "alone" (left out:
        its neighbours contradict it; may be taken back), "beyond" (left out: beyond
        the class values of the map's readings; may be taken back), "early" (left out:
        an early reading alone beyond the others at an adaptive level; may be taken back).

        While the level is unsettled (:meth:`_settled`) only spikes, stuck and zero readings are
        suspect, a re-probe's vote is judged against the level and half-contrast of the record
        with the point's readings in it, and a reading it rejects is revisited once the level
        settles (:meth:`_revisit`): until then it is not counted as a fault.
        """
        sc = self.rules
        h = self.view.level_soft()
        self.view.sync_prior(h)
        i = len(self.obs_v)
        verdict, new_status = "", "map"
        add: list[int] = []
        confirmed = False
        group = self.suspect
        plain = True
        first = not (group and self._same_point(x, self.obs_x[group[-1]]))   # the stay move is at the last one
        cv = None
        early = first and self.gp.n < sc.min_readings
        trust = self.trust()  # before any verdict below changes: the map holds exactly the "map" readings
        settled = self._settled(h)
        between = first and settled and self.gp.n >= sc.min_readings and sc.place(v, self.gp.y, h) == "between"
        if not first:
            vals = [self.obs_v[j] for j in group] + [v]
            plain = sc.suspect(self.gp, x, v, h, Told(self.obs_v[-1], np.asarray(self.obs_v + [v]), self.faults(),
                                                       trust, settled)) is None
            hv, cv = h, half_contrast(self.gp.y, h)
            if not settled:  # no contrast yet: the point's readings show what the record lacks
                allv = np.r_[self.gp.y, vals]
                hv = float(0.5 * (allv.max() + allv.min()))
                cv = half_contrast(allv, hv)
            use = sc.resolve(vals, hv, cv, [self.plain[j] for j in group] + [plain],
                             self.gp.y if settled else None)
            if use is None:
                verdict, new_status = "reprobe: disagrees, probe again", "suspect"
                self.suspect_why = "disagrees"
                group = group + [i]
            else:
                add = [j for j, u in zip(group + [i], use) if u]
                flags = dict(zip(group + [i], [self.plain[j] for j in group] + [plain]))
                # agreeing readings, or a plain one that outvoted the suspect; a lone median of
                # suspect readings is not confirmed (the later checks still apply to it)
                confirmed = len(add) >= 2 or any(flags[j] for j in add)
                verdict = f"reprobe: {len(add)} of {len(use)} readings used"
                new_status = "map" if i in add else "rejected"
                for j, u in zip(group, use):
                    self.status[j] = "map" if u else "rejected"
                    self.unsettled_vote[j] = not u and not settled
                    self.vote_c[j] = cv if not u and self.view.adaptive else None
                group = []
        else:
            add = list(group)  # the re-probe was not made: use the suspect reading after all
            for j in group:
                self.status[j] = "map"
            last = self.obs_v[-1] if self.obs_v and not self._same_point(self.obs_x[-1], x) else None
            why = sc.suspect(self.gp, x, v, h, Told(last, np.asarray(self.obs_v + [v]), self.faults(), trust, settled))
            if why:
                verdict, new_status, self.suspect_why = f"suspect: {why}", "suspect", why
                group, plain = [i], False
            else:
                add.append(i)
                group = []
        for j in add:
            xj, vj = (x, v) if j == i else (self.obs_x[j], self.obs_v[j])
            self._map_add(j, xj, vj)
        self.obs_x.append(x.copy())
        self.obs_v.append(float(v))
        self.status.append(new_status)
        self.between.append(bool(between))
        self.between_c.append(half_contrast(self.gp.y, h) if between and self.view.adaptive else None)
        self.plain.append(plain)
        self.early.append(bool(early))
        self.confirmed.append(False)
        self.unsettled_vote.append(new_status == "rejected" and not settled)
        self.vote_c.append(cv if new_status == "rejected" and self.view.adaptive else None)
        for j in add:
            self.confirmed[j] = confirmed
        self.suspect = group
        if add:
            self._recheck()
        return verdict

    def _recheck_beyond(self) -> None:
        """Leave out unconfirmed readings beyond the class values of the map; take back the others."""
        sc = self.rules
        cand = [j for j, st in enumerate(self.status)
                if (st == "map" and not self.confirmed[j]) or st == "beyond"]
        if not cand:
            return
        h = self.view.level_soft()
        self.view.sync_prior(h)
        # judged against the record (the map's readings and these), so that the readings left out
        # cannot shrink a class until its own readings look beyond it
        rec = np.asarray([self.obs_v[j] for j, st in enumerate(self.status) if st in ("map", "beyond")])
        out = sc.beyond_classes(np.asarray([self.obs_v[j] for j in cand]), rec, h)
        changed = False
        for j, o in zip(cand, out):
            st = "beyond" if o else "map"
            changed |= st != self.status[j]
            self.status[j] = st
        if changed:
            self._rebuild_map()

    def flush(self) -> bool:
        """Use a suspect reading whose re-probe will not come (the end of a recorded session);
        True if there was one."""
        if not self.suspect:
            return False
        for j in self.suspect:
            self.status[j] = "map"
            self._map_add(j, self.obs_x[j], self.obs_v[j])
        self.suspect = []
        self._recheck()
        return True

    def _revisit(self) -> None:
        """Readings rejected by a vote made against a level taken from the readings while it was
        unsettled, or against less than half today's half-contrast (the level has moved since),
        judged again now that it is settled: one that agrees with a reading of its point in the
        map is put back (both confirmed), unless it lies in between and that reading, a class
        value, does not repeat it (:meth:`~rasec_opt.screen.Screen.unrepeated_between`); the
        others' rejection stands (and counts as a fault from now on) until the half-contrast
        doubles again."""
        h = self.view.level_soft()
        self.view.sync_prior(h)
        c = half_contrast(self.gp.y, h)
        back = False
        for j, vc in enumerate(self.vote_c):
            if vc is None or not (self.unsettled_vote[j] or vc < 0.5 * c):
                continue
            self.unsettled_vote[j] = False
            self.vote_c[j] = c  # judged again only if the half-contrast doubles once more
            if self.status[j] != "rejected":
                self.vote_c[j] = None
                continue
            mates = [k for k, st in enumerate(self.status)
                     if st == "map" and self._same_point(self.obs_x[k], self.obs_x[j])]
            agree = [k for k in mates if self.rules.readings_agree(self.obs_v[j], self.obs_v[k], h, c)
                     and not self.rules.unrepeated_between(self.obs_v[j], self.obs_v[k], self.gp.y, h)]
            if agree:
                self.vote_c[j] = None
                self.status[j] = "map"
                for k in [j, *agree]:
                    self.confirmed[k] = True
                back = True
        if back:
            self._rebuild_map()

    def _recheck_early(self) -> None:
        """At a level taken from the readings: leave out an unconfirmed early reading (told before
        anything could judge it) that stands alone beyond the other readings of the map
        (Screen.lone_extreme: judged once they show two tissues), and take it back once it no
        longer does. A spike among the first readings would otherwise be half the adaptive level
        (the readings' mid-range) and every later judgement would be made against it."""
        if not self.view.adaptive:
            return
        sc = self.rules
        cand = [j for j, st in enumerate(self.status)
                if self.early[j] and not self.confirmed[j] and st in ("map", "early")]
        if not cand:
            return
        v = np.asarray(self.obs_v, dtype=float)
        # judged against the record (the map's readings and the ones left out this way), so that
        # two early readings of one value cannot keep each other out
        record = np.asarray([st in ("map", "early") for st in self.status], dtype=bool)
        changed = False
        for j in cand:
            rest = record.copy()
            rest[j] = False
            if rest.sum() < sc.min_readings:
                continue
            st = "early" if sc.lone_extreme(float(v[j]), v[rest]) else "map"
            changed |= st != self.status[j]
            self.status[j] = st
        if changed:
            self._rebuild_map()

    def _recheck(self) -> None:
        """Leave out single readings their neighbours contradict; take back those no longer
        contradicted (only against a settled level: before, there are no classes to judge by).
        Early lone extremes at an adaptive level are judged first, settled or not."""
        sc = self.rules
        self._recheck_early()
        h = self.view.level_soft()
        self.view.sync_prior(h)
        if not self._settled(h):
            return
        if any(vc is not None for vc in self.vote_c):
            self._revisit()
        self._recheck_beyond()
        alone = [j for j, st in enumerate(self.status) if st == "alone"]
        h = self.view.level_soft()
        self.view.sync_prior(h)
        c = half_contrast(self.gp.y, h)
        if alone and c > 0:
            mu, sd = self.gp.predict(np.asarray([self.obs_x[j] for j in alone]))
            back = [j for j, m, d in zip(alone, mu, sd)
                    if not ((self.obs_v[j] - h) * (m - h) < 0 and abs(m - h) >= sc.loo_confident * c
                            and d <= sc.loo_sigma * np.sqrt(self.gp.k0))]
            for j in back:
                self.status[j] = "map"
            if back:
                self._rebuild_map()
        for _ in range(3):
            idx = np.flatnonzero([st == "map" for st in self.status])
            h = self.view.level_soft()
            self.view.sync_prior(h)
            bad = sc.loo_outliers(self.gp, h, np.asarray(self.confirmed, dtype=bool)[idx])
            if not len(bad):
                break
            self.status[int(idx[bad[0]])] = "alone"
            self._rebuild_map()
