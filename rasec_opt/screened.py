"""Outlier screening inside the planner: which told readings the map uses.

:class:`ScreeningMixin` gives :class:`~rasec_opt.planner.Planner` the
bookkeeping of the ``outliers`` option (the rules are in
:mod:`rasec_opt.screen`): a suspect reading waits for its re-probe, readings
outvoted by their re-probes are rejected, and single readings their
neighbours contradict are left out of the map (and taken back once they are
no longer contradicted), and at an adaptive level an early reading alone beyond
the others waits until it no longer is.
"""

from __future__ import annotations

import copy

import numpy as np

from .screen import half_contrast

__all__ = ["ScreeningMixin"]


class ScreeningMixin:
    """The screening state of a planner (see the module docstring)."""

    @property
    def left_out(self) -> np.ndarray:
        """Indices of the told readings the map does not use now (see the ``outliers`` option)."""
        return np.flatnonzero([st != "map" for st in self._status])

    @property
    def _between(self) -> list[bool]:
        """Per told reading: the first reading of its point, and in between the classes when told."""
        return self.__dict__.setdefault("_screen_between", [])

    @property
    def _unsettled_vote(self) -> list[bool]:
        """Per told reading: rejected by a vote made while the level was unsettled (to be revisited)."""
        return self.__dict__.setdefault("_screen_unsettled", [])

    @property
    def _vote_c(self) -> list[float | None]:
        """Per told reading rejected by a vote at an adaptive level: the half-contrast the vote used."""
        return self.__dict__.setdefault("_screen_vote_c", [])

    @property
    def _between_c(self) -> list[float | None]:
        """Per told reading flagged in between at an adaptive level: the half-contrast of the map
        just after it was told (the reading itself included when it was used)."""
        return self.__dict__.setdefault("_screen_between_c", [])

    @property
    def _early(self) -> list[bool]:
        """Per told reading: not a re-probe of a suspect, and told while the map held fewer than
        ``min_readings`` readings (so before anything could judge it)."""
        return self.__dict__.setdefault("_screen_early", [])

    def _settled(self, h: float) -> bool:
        """The level is settled: a given level always, one taken from the readings once the map's
        readings show two classes about it (Screen.level_settled)."""
        return self.problem.model.level != "adaptive" or self.screen.level_settled(self.gp.y, h)

    def _flagged_between(self) -> list[int]:
        """The told readings flagged in between whose flag still holds: one set against less than
        half today's half-contrast was set against a level that has moved since."""
        c = half_contrast(self.gp.y, self._level())
        bc = self._between_c
        return [j for j, b in enumerate(self._between) if b and (bc[j] is None or bc[j] >= 0.5 * c)]

    def _trust(self) -> int:
        """In-between readings the record shows genuine minus those it shows wrong (Screen.between_trust)."""
        idx = self._flagged_between()
        if not idx:
            return 0
        row = np.cumsum([st == "map" for st in self._status]) - 1
        rows = np.asarray([row[j] if self._status[j] == "map" else -1 for j in idx])
        h = self._level()
        self._sync_prior(h)
        status = ["pending" if self._unsettled_vote[j] else self._status[j] for j in idx]
        return self.screen.between_trust(self.gp, h, rows, status, [self._repeated_between(j) for j in idx])

    def _repeated_between(self, j: int) -> bool:
        """In-between reading j is confirmed by a re-probe of its point that read the same value,
        within the sensor's noise (:meth:`~rasec_opt.screen.Screen.repeats`): a partial contact
        repeats. A re-probe that agrees only loosely (within ``agree`` · c) agrees with a wrong
        in-between value near a class as well: it shows the point's class, not that the
        sensor's in-between readings are genuine."""
        if not self._confirmed[j]:
            return False
        x, v = self._obs_x[j], self._obs_v[j]
        h = self._level()
        return any(k != j and self._status[k] == "map" and self._same_point(self._obs_x[k], x)
                   and self.screen.repeats(v, self._obs_v[k], self.gp.y, h) for k in range(len(self._status)))

    def _doubtful(self) -> np.ndarray:
        """Per reading in the map (in its order): the screen cannot vouch for its value. That is
        a reading that lay between the classes when it was told and that no re-probe confirmed,
        as long as the record does not show in-between readings genuine (:meth:`_trust` ≤ 0): a
        wrong value inside the readings' range looks like a partial contact, and only the record
        tells which a sensor gives. Judged when told, not against today's class values: a class
        value that wrong readings have pulled outwards (a saturated sensor) would make the
        class's own readings look in between. The band models read a doubtful in-between
        reading as no class (:attr:`StepState.doubtful`)."""
        use = [j for j, st in enumerate(self._status) if st == "map"]
        if self._trust() > 0:
            return np.zeros(len(use), dtype=bool)
        flagged = set(self._flagged_between())
        return np.asarray([j in flagged and not self._confirmed[j] for j in use], dtype=bool)

    def _faults(self) -> int:
        """Readings the screen has found wrong so far: outvoted by their re-probes, or beyond
        the class values of the map."""
        return sum(st in ("rejected", "beyond") and not u for st, u in zip(self._status, self._unsettled_vote))

    def _same_point(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Two tells are one point pressed again (:meth:`~rasec_opt.screen.Screen.same_point`)."""
        return self.screen.same_point(a, b, self.problem.workspace.spacing_mm)

    def _sync_probed(self) -> None:
        """The solvers' ``probed`` mask: grid points with a reading in the map, or waiting for
        a re-probe, at the grid point or as one point with it (:meth:`_same_point`: a robot
        lands a little off). A point whose readings are all left out counts as unprobed again,
        so that a solver that covers the patch by the map's points (``gp.X``) and skips probed
        points sees one picture of it."""
        self._probed[:] = False
        for j, st in enumerate(self._status):
            if st in ("map", "suspect"):
                x = self._obs_x[j]
                i = self.problem.workspace.nearest_index(x)
                if self._same_point(x, self.grid[i]):
                    self._probed[i] = True

    def _rebuild_map(self) -> None:
        use = np.asarray([st == "map" for st in self._status], dtype=bool)
        X = np.asarray(self._obs_x, dtype=float).reshape(-1, 2)[use]
        extra = self._extra_var
        e = [extra.get(j, 0.0) for j in np.flatnonzero(use)]
        self.gp.reset_data(X, np.asarray(self._obs_v, dtype=float)[use], e if any(e) else None)

    @property
    def _extra_var(self) -> dict[int, float]:
        """Extra noise variance of the readings the map down-weights (index -> variance)."""
        return self.__dict__.setdefault("_screen_extra_var", {})

    def _map_add(self, j: int, x: np.ndarray, v: float) -> None:
        """Put reading j into the map, down-weighted if it lies between the class values."""
        h = self._level()
        e = self.screen.extra_noise_var(v, self.gp.y, h)
        if e:
            self._extra_var[j] = e
        else:
            self._extra_var.pop(j, None)
        self.gp.add(x, v, e)

    def _screen_snapshot(self) -> tuple:
        """Everything a screened tell changes (the per-reading records, the pending re-probe,
        the map's data), so that a tell that fails half-way leaves the planner as it was."""
        extra = {k: copy.copy(val) for k, val in self.__dict__.items() if k.startswith("_screen_")}
        own = [list(self._obs_x), list(self._obs_v), list(self._status), list(self._confirmed),
               list(self._plain), list(self._suspect), self._suspect_why]
        return extra, own, self.gp.n, self.gp.X.copy(), self.gp.y.copy(), self.gp.extra_noise_var.copy()

    def _screen_restore(self, snap: tuple) -> None:
        extra, own, n, X, y, e = snap
        for k in [k for k in self.__dict__ if k.startswith("_screen_")]:
            del self.__dict__[k]
        self.__dict__.update(extra)
        (self._obs_x, self._obs_v, self._status, self._confirmed, self._plain, self._suspect,
         self._suspect_why) = own
        if self.gp.n != n or not (np.array_equal(self.gp.X, X) and np.array_equal(self.gp.y, y)):
            self.gp.reset_data(X, y, e if e.any() else None)

    def _screen_tell(self, x: np.ndarray, v: float) -> str:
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
        sc = self.screen
        h = self._level()
        self._sync_prior(h)
        i = len(self._obs_v)
        verdict, new_status = "", "map"
        add: list[int] = []
        confirmed = False
        group = self._suspect
        plain = True
        first = not (group and self._same_point(x, self._obs_x[group[-1]]))   # the stay move is at the last one
        cv = None
        early = first and self.gp.n < sc.min_readings
        trust = self._trust()  # before any verdict below changes: the map holds exactly the "map" readings
        settled = self._settled(h)
        between = first and settled and self.gp.n >= sc.min_readings and sc.place(v, self.gp.y, h) == "between"
        if not first:
            vals = [self._obs_v[j] for j in group] + [v]
            plain = sc.suspect(self.gp, x, v, h, self._obs_v[-1], told=np.asarray(self._obs_v + [v]), faults=self._faults(),
                               trust=trust, settled=settled) is None
            hv, cv = h, half_contrast(self.gp.y, h)
            if not settled:  # no contrast yet: the point's readings show what the record lacks
                allv = np.r_[self.gp.y, vals]
                hv = float(0.5 * (allv.max() + allv.min()))
                cv = half_contrast(allv, hv)
            use = sc.resolve(vals, hv, cv, [self._plain[j] for j in group] + [plain],
                             self.gp.y if settled else None)
            if use is None:
                verdict, new_status = "reprobe: disagrees, probe again", "suspect"
                self._suspect_why = "disagrees"
                group = group + [i]
            else:
                add = [j for j, u in zip(group + [i], use) if u]
                flags = dict(zip(group + [i], [self._plain[j] for j in group] + [plain]))
                # agreeing readings, or a plain one that outvoted the suspect; a lone median of
                # suspect readings is not confirmed (the later checks still apply to it)
                confirmed = len(add) >= 2 or any(flags[j] for j in add)
                verdict = f"reprobe: {len(add)} of {len(use)} readings used"
                new_status = "map" if i in add else "rejected"
                for j, u in zip(group, use):
                    self._status[j] = "map" if u else "rejected"
                    self._unsettled_vote[j] = not u and not settled
                    self._vote_c[j] = cv if not u and self.problem.model.level == "adaptive" else None
                group = []
        else:
            add = list(group)  # the re-probe was not made: use the suspect reading after all
            for j in group:
                self._status[j] = "map"
            last = self._obs_v[-1] if self._obs_v and not self._same_point(self._obs_x[-1], x) else None
            why = sc.suspect(self.gp, x, v, h, last, told=np.asarray(self._obs_v + [v]), faults=self._faults(),
                             trust=trust, settled=settled)
            if why:
                verdict, new_status, self._suspect_why = f"suspect: {why}", "suspect", why
                group, plain = [i], False
            else:
                add.append(i)
                group = []
        for j in add:
            xj, vj = (x, v) if j == i else (self._obs_x[j], self._obs_v[j])
            self._map_add(j, xj, vj)
        self._obs_x.append(x.copy())
        self._obs_v.append(float(v))
        self._status.append(new_status)
        self._between.append(bool(between))
        self._between_c.append(half_contrast(self.gp.y, h) if between and self.problem.model.level == "adaptive" else None)
        self._plain.append(plain)
        self._early.append(bool(early))
        self._confirmed.append(False)
        self._unsettled_vote.append(new_status == "rejected" and not settled)
        self._vote_c.append(cv if new_status == "rejected" and self.problem.model.level == "adaptive" else None)
        for j in add:
            self._confirmed[j] = confirmed
        self._suspect = group
        if add:
            self._recheck()
        return verdict

    def _recheck_beyond(self) -> None:
        """Leave out unconfirmed readings beyond the class values of the map; take back the others."""
        sc = self.screen
        cand = [j for j, st in enumerate(self._status)
                if (st == "map" and not self._confirmed[j]) or st == "beyond"]
        if not cand:
            return
        h = self._level()
        self._sync_prior(h)
        # judged against the record (the map's readings and these), so that the readings left out
        # cannot shrink a class until its own readings look beyond it
        rec = np.asarray([self._obs_v[j] for j, st in enumerate(self._status) if st in ("map", "beyond")])
        out = sc.beyond_classes(np.asarray([self._obs_v[j] for j in cand]), rec, h)
        changed = False
        for j, o in zip(cand, out):
            st = "beyond" if o else "map"
            changed |= st != self._status[j]
            self._status[j] = st
        if changed:
            self._rebuild_map()

    def _flush_suspect(self) -> None:
        """Use a suspect reading whose re-probe will not come (the end of a recorded session)."""
        if self._suspect:
            for j in self._suspect:
                self._status[j] = "map"
                self._map_add(j, self._obs_x[j], self._obs_v[j])
            self._suspect = []
            self._recheck()

    def _revisit(self) -> None:
        """Readings rejected by a vote made against a level taken from the readings while it was
        unsettled, or against less than half today's half-contrast (the level has moved since),
        judged again now that it is settled: one that agrees with a reading of its point in the
        map is put back (both confirmed), unless it lies in between and that reading, a class
        value, does not repeat it (:meth:`~rasec_opt.screen.Screen.unrepeated_between`); the
        others' rejection stands (and counts as a fault from now on) until the half-contrast
        doubles again."""
        h = self._level()
        self._sync_prior(h)
        c = half_contrast(self.gp.y, h)
        back = False
        for j, vc in enumerate(self._vote_c):
            if vc is None or not (self._unsettled_vote[j] or vc < 0.5 * c):
                continue
            self._unsettled_vote[j] = False
            self._vote_c[j] = c  # judged again only if the half-contrast doubles once more
            if self._status[j] != "rejected":
                self._vote_c[j] = None
                continue
            mates = [k for k, st in enumerate(self._status)
                     if st == "map" and self._same_point(self._obs_x[k], self._obs_x[j])]
            agree = [k for k in mates if self.screen.readings_agree(self._obs_v[j], self._obs_v[k], h, c)
                     and not self.screen.unrepeated_between(self._obs_v[j], self._obs_v[k], self.gp.y, h)]
            if agree:
                self._vote_c[j] = None
                self._status[j] = "map"
                for k in [j, *agree]:
                    self._confirmed[k] = True
                back = True
        if back:
            self._rebuild_map()

    def _recheck_early(self) -> None:
        """At a level taken from the readings: leave out an unconfirmed early reading (told before
        anything could judge it) that stands alone beyond the other readings of the map
        (Screen.lone_extreme: judged once they show two tissues), and take it back once it no
        longer does. A spike among the first readings would otherwise be half the adaptive level
        (the readings' mid-range) and every later judgement would be made against it."""
        if self.problem.model.level != "adaptive":
            return
        sc = self.screen
        cand = [j for j, st in enumerate(self._status)
                if self._early[j] and not self._confirmed[j] and st in ("map", "early")]
        if not cand:
            return
        v = np.asarray(self._obs_v, dtype=float)
        # judged against the record (the map's readings and the ones left out this way), so that
        # two early readings of one value cannot keep each other out
        record = np.asarray([st in ("map", "early") for st in self._status], dtype=bool)
        changed = False
        for j in cand:
            rest = record.copy()
            rest[j] = False
            if rest.sum() < sc.min_readings:
                continue
            st = "early" if sc.lone_extreme(float(v[j]), v[rest]) else "map"
            changed |= st != self._status[j]
            self._status[j] = st
        if changed:
            self._rebuild_map()

    def _recheck(self) -> None:
        """Leave out single readings their neighbours contradict; take back those no longer
        contradicted (only against a settled level: before, there are no classes to judge by).
        Early lone extremes at an adaptive level are judged first, settled or not."""
        sc = self.screen
        self._recheck_early()
        h = self._level()
        self._sync_prior(h)
        if not self._settled(h):
            return
        if any(vc is not None for vc in self._vote_c):
            self._revisit()
        self._recheck_beyond()
        alone = [j for j, st in enumerate(self._status) if st == "alone"]
        h = self._level()
        self._sync_prior(h)
        c = half_contrast(self.gp.y, h)
        if alone and c > 0:
            mu, sd = self.gp.predict(np.asarray([self._obs_x[j] for j in alone]))
            back = [j for j, m, d in zip(alone, mu, sd)
                    if not ((self._obs_v[j] - h) * (m - h) < 0 and abs(m - h) >= sc.loo_confident * c
                            and d <= sc.loo_sigma * np.sqrt(self.gp.k0))]
            for j in back:
                self._status[j] = "map"
            if back:
                self._rebuild_map()
        for _ in range(3):
            idx = np.flatnonzero([st == "map" for st in self._status])
            h = self._level()
            self._sync_prior(h)
            bad = sc.loo_outliers(self.gp, h, np.asarray(self._confirmed, dtype=bool)[idx])
            if not len(bad):
                break
            self._status[int(idx[bad[0]])] = "alone"
            self._rebuild_map()
