"""The fault catalogue: each fault of ``[faults]`` injected where it hurts most in a scenario's trip.

The places come from the scenario's own fault-free run (the ``nominal`` case, run first):

* ``drag_peak``: the largest drive current of the acceleration (the EDS drag peak, on the wheels);
* ``top_speed``: the end of the acceleration (highest back-EMF while still thrusting: the
  voltage margin is least);
* ``cruise``: the first cruise sample (``metrics.cruise_mask``: levitated at ``v_max``);
* ``curve``: the start of the first curve's full curvature (after its entry clothoid; the
  lateral and roll demand is greatest).

Each case is the scenario with one fault from that time (or from its start, for a window).
The wayside cases (the long stator's: one wayside inverter trips, a section switched on late, a
feeder open) run the scenario over guideway-fixed stator sections (``lsm.stator = "sections"``, at the
scenario's section length); their fault hits the left-side section just ahead of the vehicle at the
place (:func:`section_ahead_m`: the first whose switch-on is still due), which the vehicle then runs
across at the place's speed. The nominal run gives their places too: over sections the trip runs the
same to within millimetres (docs/guide/sections.md). Its row (:func:`maglev_mj.metrics.fault_outcome`) says what happened, and its :class:`Limit`
rows state what the catalogue accepts: :func:`check_limits` names every one broken.

A train (``train.cars > 1``) has its own catalogue, :data:`TRAIN_CASES` (:func:`catalogue_for`): a car's
drives lost, a car's gap sensor lost, the whole train's power lost, each row every car's outcome and the
train's worst (:func:`maglev_mj.metrics.train_fault_outcome`) under the same limits, and the couplers'.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ..metrics import acceleration_end_index, cruise_mask, fault_outcome, peak_current, train_fault_outcome
from ..params import Params
from ..track import Alignment

__all__ = ["CASES", "TRAIN_CASES", "as_catalogued", "catalogue_for", "fault_cars", "simulation", "plot_channels",
           "FaultCase", "Limit", "PLACES", "broken_limits", "case_overrides", "check_limits", "fault_places",
           "outcome_line", "plan", "run_case", "PLOT_CHANNELS", "section_ahead_m", "CATALOGUED_ON", "catalogued_on",
           "catalogue_reference"]

PLACES = ("drag_peak", "top_speed", "cruise", "curve")


@dataclass(frozen=True)
class Limit:
    """What the catalogue accepts of one row value: ``key op value`` (``op`` ``"<="``, ``">="`` or
    ``"=="``; a None value breaks an inequality unless ``none_holds``), and why."""

    key: str
    op: str
    value: Any
    why: str
    none_holds: bool = False  #: a None value (e.g. no landing) holds the inequality

    def holds(self, row: dict) -> bool:
        got = row.get(self.key)
        if self.op == "==":
            return got == self.value
        if got is None or (isinstance(got, float) and math.isnan(got)):
            return self.none_holds
        return got <= self.value if self.op == "<=" else got >= self.value


@dataclass(frozen=True)
class FaultCase:
    """One case: ``fault`` (what fails), ``where`` (a :data:`PLACES` name, or "" for the
    nominal run), the ``[faults]`` key that takes the time (None: no fault) and the other
    overrides, its :class:`Limit` rows and the limits it is known to break (a finding of the
    catalogue with its reason; the tests hold it to exactly those), and those it breaks only over a
    whole trip, beyond the 2 s after the fault that the tests run (``known_broken_trip``)."""

    name: str
    fault: str
    where: str
    time_key: str | None
    overrides: tuple[tuple[str, Any], ...] = ()
    limits: tuple[Limit, ...] = field(default=())
    known_broken: tuple[tuple[str, str], ...] = ()  #: (limit key, why): what the catalogue finds broken
    #: (limit key, why): broken only later in the trip (a row of a shorter run may hold it)
    known_broken_trip: tuple[tuple[str, str], ...] = ()
    #: a wayside case: the ``[faults]`` key that takes the station of the left section it hits
    #: (:func:`section_ahead_m` at the place); None: not a wayside case
    station_key: str | None = None
    #: a late switch: how late (s of travel at the place's speed, the profile's v max at ``top_speed``)
    late_s: float = 0.0
    #: the substations the scenario must have for the case (a back-feed needs a neighbour): fewer, and
    #: :func:`catalogue_for` leaves it out
    min_substations: int = 1

    @property
    def nominal(self) -> bool:
        """The fault-free run (no fault time, no faulty section)."""
        return self.time_key is None and self.station_key is None


#: a single wheel never carries more than the whole vehicle's weight (the nominal trip: 0.54 in
#: the curve's guidance-wheel contact)
_WHEEL_LIMIT_WEIGHTS = 1.0
#: the braking a fault may cause: the EDS drag alone at its peak, drives off on the wheels, gives
#: about 0.3 g (drag / mass); a fault that brakes harder than the magnets' own drag is a finding
_DECEL_LIMIT_G = 0.35
#: across: the nominal trip already reaches 0.31 g in the 50 m curve at 10 m/s (uncompensated 0.2 g
#: plus the guidance-wheel contact of the reconstructed laws); a fault may add 0.04 g
_LATERAL_LIMIT_G = 0.35

_ON = Limit("stayed_on_guideway", "==", True, "the run must not stop: no gap closed, no lateral limit passed")
_CLEAR = Limit("least_lsm_gap_m", ">=", 0.005,
               "the vertical limiting wheels keep the arrays 5 mm under the LSM stator (travel 20 mm of 36 mm)")
_LAT = Limit("least_lateral_clearance_m", ">=", 0.0, "the arrays stay within the guidance wheels' travel")


def _common() -> tuple[Limit, ...]:
    return (_ON, _CLEAR, _LAT,
            Limit("peak_decel_along_g", "<=", _DECEL_LIMIT_G, "no harder than the EDS drag peak alone brakes"),
            Limit("peak_accel_across_g", "<=", _LATERAL_LIMIT_G, "at most 0.04 g above the nominal curve's"),
            Limit("peak_wheel_weights", "<=", _WHEEL_LIMIT_WEIGHTS, "one wheel carries at most the weight"))


_LANDS_AT_ONCE = Limit("landing_speed_m_s", ">=", 7.5,
                       "heave, pitch and roll are unstable open loop once levitated (physics.md): it lands "
                       "within a second, close to the speed of the fault")
_HOLDS = Limit("landing_speed_m_s", "<=", 5.5,
               "the controller replaces the dead reading by its estimate: it flies on, landing (if at all) "
               "where the trip brings it down (nominal touch-down 4.81 m/s)", none_holds=True)
_FLIES_ON = Limit("landing_speed_m_s", "<=", 7.0,
                  "the vertical loop's integrators make up the lift the weak arrays lost with the d current: it flies "
                  "on, landing (if at all) as the trip slows it (nominal touch-down 4.81 m/s; weak arrays lift less "
                  "at a speed and set it down sooner: 4.89 m/s, and 5.69 on the full-size car)", none_holds=True)
_LANDING_BRAKES = ("the vehicle lands at 10 m/s with the normal force lost or swinging: the landing on the "
                   "wheels brakes the secondary beyond the drag's 0.35 g")
#: the same landings yaw the vehicle onto its guidance wheels (at +-1.6 m, wheels.wheelbase_m); the arrays' ends at
#: +-2.25 m swing 1.4 times as far, so a segment's lateral offset passes the wheels' 20 mm travel by 7 mm while no
#: wheel is beyond its own (measured: 43-47 kN on a guidance wheel, 4-5 mm into its tyre)
_LANDING_YAWS = ("the landing yaws the vehicle onto its guidance wheels at +-1.6 m: the arrays' ends at +-2.25 m swing "
                 "1.4 times as far, 7 mm past the wheels' 20 mm travel")

_SECTIONS = (("lsm.stator", "sections"),)
#: a wayside fault must be ridden through: the other sections under the vehicle keep its thrust and its
#: attitude, so it must not land at speed (the nominal touch-down, at the end of the trip, is at 4.81 m/s)
_RIDES_THROUGH = Limit("landing_speed_m_s", "<=", 5.5,
                       "the sections left under the vehicle carry it across the dead one: it flies on, landing (if "
                       "at all) where the trip brings it down (nominal touch-down 4.81 m/s)", none_holds=True)
_DEAD_SECTION_LANDS = ("a whole dead section (0.6 of an array) leaves the left segments over it without id, and the "
                       "sections are sized for pitch authority, not redundancy: the left side touches its wheels "
                       "at speed (9.95 m/s on the baseline; least LSM gap 11.8 mm, 0.12-0.16 g along)")
#: a dip below the back-EMF: measured on the baseline, the deceleration peaks inside the dip, before any wheel touches
_DIODES_BRAKE = ("through the dip the blocked inverters' diodes rectify the LSM's back-EMF (850 V line peak at 10 m/s) "
                 "into the halved 600 V link: their current brakes the vehicle (about -46 kN) beyond the drag's 0.35 g; "
                 "the wheels touch only after it")
#: a drive shorted to the end at 10 m/s (drive/faults.py): its winding carries the back-EMF's current, id about -4 pu
#: and iq about -1.2 pu, so it brakes (and lifts its corner onto the vertical limiting wheels) until the landing
_SHORT_BRAKES = ("the shorted drive's back-EMF current (id -4.4 pu, iq -1.2 pu at 10 m/s) brakes its corner and lifts "
                 "it onto the vertical limiting wheels: 0.45 g along, the trip stalls")
_ALL_SHORTED_BRAKE = ("every winding shorted at 10 m/s: their back-EMF currents (id -4.3 pu, iq -1.2 pu: w L / R "
                      "is only 4.4 on the test vehicle) brake it at 1.3 g, to rest in 5 m (freewheeling: 0.25 g, 28 m)")
_ALL_SHORTED_LIFT = ("the shorted windings' id of -4.3 pu lifts the vehicle by EQ5 (linear in current: an iron-cored "
                     "stator would saturate) onto its vertical limiting wheels with 1.6 times its weight, 0.06 mm "
                     "into their 5 mm")
#: the same with the drives' thermal protection (drive/thermal.py): the short's 4.5 pu trips the junction replica (2 pu,
#: 1 s, from 0.87 pu at cruise: 0.18 s by tau ln((x^2 - x0^2) / (x^2 - L^2))) 0.195 s into it
_SHORT_UNTIL_TRIP_BRAKES = ("the short brakes at up to 0.88 g for the 0.195 s until the drives' junction replicas reach "
                            "their 2 pu and trip them to their diodes (which then brake it to rest in 25 m)")
_SHORT_UNTIL_TRIP_LIFTS = ("the short's id lifts the vehicle onto its vertical limiting wheels within 50 ms, before the "
                           "thermal trip: 1.6 times its weight, as without the protection")
#: the eddy-current brake's force on top of the EDS drag (maglev_mj/eddy_brake.py): measured on the baseline
_EDDY_BRAKES = ("the eddy-current brake's 0.2 g (near its peak at 9.9 m/s) adds to the EDS drag and the landing's wheels: "
                "0.40 g along; at rest in 17.5 m instead of 27.6")
#: a wayside inverter shorted: each section it is switched to carries the back-EMF's current as the arrays pass
_SHORTED_SECTION_LIFTS = ("each section the shorted inverter is switched to carries its back-EMF's current (up to 4.6 "
                          "pu, id < 0) as the left arrays pass: it lifts them onto the vertical limiting wheels, one "
                          "with 0.97 of the weight, 0.22 mm into their 5 mm")
_SHORTED_SECTION_BRAKES = ("later in the trip, at 3.2 m/s in the service braking (8.7 s after the fault on the "
                           "baseline: 0.55 g), the vehicle, on its wheels, crosses a shorted section carrying 3.3 pu "
                           "while the EDS drag is near its 3-4 m/s peak")
_SHORTED_SECTION_LANDS = ("lifted and braked at one corner, section after section, the vehicle loses its attitude and "
                          "touches its start-off wheels at speed (9.96 m/s on the baseline)")
#: a changeover 100 ms late: a vacuum contactor's closing time is 30-100 ms (so "late" is a second one's
#: worth, or a relay of the switchgear's logic a cycle behind)
_LATE_S = 0.1

#: the catalogue (the nominal run first: it gives the places)
CASES: tuple[FaultCase, ...] = (
    FaultCase("nominal", "none", "", None, (), _common() + (Limit("trip_completed", "==", True, "the trip is done"),)),
    FaultCase("power_off_cruise", "every drive off (total power loss)", "cruise", "faults.power_off_s", (),
              _common() + (_LANDS_AT_ONCE,)),
    FaultCase("power_off_drag_peak", "every drive off (total power loss)", "drag_peak", "faults.power_off_s", (),
              _common()),
    FaultCase("drive_off_drag_peak", "drive 0 off (left front)", "drag_peak", "faults.drive_off_s",
              (("faults.drive_off_index", 0),), _common()),
    FaultCase("drive_off_curve", "drive 0 off (left front)", "curve", "faults.drive_off_s",
              (("faults.drive_off_index", 0),), _common()),
    FaultCase("gap_sensor_dead_curve", "gap sensor 0 dead (reads 0)", "curve", "faults.gap_sensor_fault_s",
              (("faults.gap_sensor_mode", "dead"), ("faults.gap_sensor_index", 0)), _common() + (_HOLDS,)),
    FaultCase("gap_sensor_stuck_curve", "gap sensor 0 stuck", "curve", "faults.gap_sensor_fault_s",
              (("faults.gap_sensor_mode", "stuck"), ("faults.gap_sensor_index", 0)), _common()),
    FaultCase("marks_lost_cruise", "position marks lost for 0.1 s", "cruise", "faults.marks_lost_s",
              (("faults.marks_lost_duration_s", 0.1),), _common(),
              known_broken=(("peak_decel_along_g", _LANDING_BRAKES),)),
    FaultCase("dc_sag_top_speed", "DC link sags by 30 %", "top_speed", "faults.dc_sag_s",
              (("faults.dc_sag_fraction", 0.3),), _common(),
              known_broken=(("peak_decel_along_g", _LANDING_BRAKES), ("least_lateral_clearance_m", _LANDING_YAWS))),
    # a voltage dip with the inverters' undervoltage protection (drive.protection): blocked through the dip, restarted
    # 50 ms after; 0.15 s without active forces is enough to set the vehicle down (heave, pitch and roll unstable open
    # loop), and the restarted drives lift it again: over the whole trip it is done (docs/guide/faults.md)
    FaultCase("dc_dip_cruise", "a 100 ms dip to half the DC link; the protection blocks, restarts 50 ms after",
              "cruise", "faults.dc_sag_s",
              (("faults.dc_sag_fraction", 0.5), ("faults.dc_sag_duration_s", 0.1),
               ("inverter.undervoltage_trip_pu", 0.67), ("inverter.undervoltage_restart_s", 0.05)),
              _common() + (_LANDS_AT_ONCE,),
              known_broken=(("peak_decel_along_g", _DIODES_BRAKE),)),
    # the same dip with a slow restart (0.5 s), which sets the vehicle down on its wheels for 0.6 s: the ATO's service
    # recovery (control/recovery.py) re-plans the trip from the slowed vehicle instead of chasing it past the line's
    # speed, so the trip is done, late (docs/guide/faults.md)
    FaultCase("dc_dip_slow_restart_cruise", "the dip with a 0.5 s restart, the service recovery on", "cruise",
              "faults.dc_sag_s",
              (("faults.dc_sag_fraction", 0.5), ("faults.dc_sag_duration_s", 0.1),
               ("inverter.undervoltage_trip_pu", 0.67), ("inverter.undervoltage_restart_s", 0.5),
               ("controller.recovery_speed_error_m_s", 0.5)),
              _common() + (_LANDS_AT_ONCE,),
              known_broken=(("peak_decel_along_g", _DIODES_BRAKE),)),  # (its landing put 1.26 of the weight on one
    # start-off wheel until the vertical loop's integrators stopped winding up against the current limit: 0.70 since)
    # a drive shorted (drive/faults.py): a switch failed short, the protection's active short circuit, the output
    # contactor opening 100 ms later (then as drive_off); held: the contactor does not open (docs/guide/faults.md)
    FaultCase("short_circuit_cruise", "drive 0 shorted (left front), its contactor open 0.1 s later", "cruise",
              "faults.short_circuit_s", (("faults.short_circuit_index", 0), ("faults.short_circuit_duration_s", 0.1)),
              _common()),
    FaultCase("short_circuit_held_cruise", "drive 0 shorted (left front) to the end", "cruise",
              "faults.short_circuit_s", (("faults.short_circuit_index", 0),), _common(),
              known_broken=(("peak_decel_along_g", _SHORT_BRAKES),)),
    # the active short circuit as every drive's safe state, against power_off_cruise's freewheeling diodes
    FaultCase("power_off_short_circuit_cruise", "every drive off, their terminals shorted (the active short circuit)",
              "cruise", "faults.power_off_s", (("inverter.safe_state", "short_circuit"),), _common(),
              known_broken=(("peak_decel_along_g", _ALL_SHORTED_BRAKE),
                            ("least_lsm_gap_m", _ALL_SHORTED_LIFT),
                            ("peak_wheel_weights", _ALL_SHORTED_LIFT))),
    # ... and with the drives' thermal protection on (drive/thermal.py): the short's 4-6 pu heats the semiconductors'
    # junction replica to its 2 pu limit within a quarter of a second, the drives trip to their diodes
    FaultCase("power_off_short_circuit_thermal_cruise", "every drive off, their terminals shorted, the drives' thermal "
              "protection on", "cruise", "faults.power_off_s",
              (("inverter.safe_state", "short_circuit"), ("inverter.thermal_trip", True)), _common(),
              known_broken=(("peak_decel_along_g", _SHORT_UNTIL_TRIP_BRAKES),
                            ("least_lsm_gap_m", _SHORT_UNTIL_TRIP_LIFTS),
                            ("peak_wheel_weights", _SHORT_UNTIL_TRIP_LIFTS))),
    # ... and with the eddy-current brake fitted (maglev_mj/eddy_brake.py): the fail-safe applies it 0.3 s into the
    # loss of propulsion, its force built over 0.5 s
    FaultCase("power_off_eddy_brake_cruise", "every drive off; the eddy-current brake (2 m/s^2 at its 10 m/s peak) "
              "applies on the loss of propulsion", "cruise", "faults.power_off_s",
              (("brake.eddy_peak_decel_m_s2", 2.0),), _common() + (_LANDS_AT_ONCE,),
              known_broken=(("peak_decel_along_g", _EDDY_BRAKES),)),
    # a magnet segment's arrays, or every segment's, lose part of their field (maglev_mj/demagnetisation.py): the
    # controller finds the lift lost in its gaps and makes it up with the d current (docs/guide/faults.md)
    FaultCase("demagnetised_cruise", "magnet segment 0 (left front) loses 30 % of its field over 1 s", "cruise",
              "faults.demagnetisation_s",
              (("faults.demagnetisation_index", 0), ("faults.demagnetisation_fraction", 0.3),
               ("faults.demagnetisation_ramp_s", 1.0)), _common() + (_FLIES_ON,)),
    FaultCase("demagnetised_all_cruise", "every magnet segment loses 10 % of its field over 1 s (the magnets hot)",
              "cruise", "faults.demagnetisation_s",
              (("faults.demagnetisation_index", -1), ("faults.demagnetisation_fraction", 0.1),
               ("faults.demagnetisation_ramp_s", 1.0)), _common() + (_FLIES_ON,)),
    FaultCase("inverter_level_top_speed", "inverter top level failed", "top_speed", "faults.inverter_level_fault_s",
              (("faults.inverter_failed_level", -1),), _common(),
              known_broken=(("peak_decel_along_g", _LANDING_BRAKES), ("least_lateral_clearance_m", _LANDING_YAWS))),
    # the long stator's wayside (issue 23): where each hurts most is said in docs/guide/faults.md
    FaultCase("wayside_inverter_trip_top_speed", "wayside inverter 0 trips (every N-th left section dead)",
              "top_speed", "faults.drive_off_s", _SECTIONS + (("faults.drive_off_index", 0),),
              _common() + (_RIDES_THROUGH,), known_broken=(("landing_speed_m_s", _DEAD_SECTION_LANDS),)),
    FaultCase("wayside_inverter_short_top_speed", "wayside inverter 0 shorted (every N-th left section shorted as "
              "the vehicle passes)", "top_speed", "faults.short_circuit_s",
              _SECTIONS + (("faults.short_circuit_index", 0),), _common() + (_RIDES_THROUGH,),
              known_broken=(("landing_speed_m_s", _SHORTED_SECTION_LANDS), ("least_lsm_gap_m", _SHORTED_SECTION_LIFTS)),
              known_broken_trip=(("peak_decel_along_g", _SHORTED_SECTION_BRAKES),)),
    FaultCase("switch_late_top_speed", "a left section switched on 100 ms late", "top_speed", None,
              _SECTIONS, _common() + (_RIDES_THROUGH,), station_key="faults.wayside_fault_station_m",
              late_s=_LATE_S),
    FaultCase("feeder_fault_top_speed", "a left section's feeder open (the section dead)", "top_speed",
              "faults.feeder_fault_s", _SECTIONS, _common() + (_RIDES_THROUGH,),
              station_key="faults.wayside_fault_station_m",
              known_broken=(("landing_speed_m_s", _DEAD_SECTION_LANDS),)),
    # without id the vehicle cannot hold its gap and goes to a stop: the test vehicle down onto its running
    # wheels (after touching its vertical limiting ones), the full-size car up onto its vertical limiting
    # wheels, which carry it on (docs/guide/faults.md); the common limits hold for both
    FaultCase("substation_trip_top_speed", "the substation feeding the vehicle trips (its stretch's sections dead)",
              "top_speed", "faults.substation_trip_s", _SECTIONS, _common(),
              station_key="faults.substation_trip_station_m"),
    # the N-1 contingency: the neighbours feed the stretch through their tie switches, over longer feeders; the
    # drives' DC link must have the headroom for their drop, or the vehicle loses thrust and attitude there
    FaultCase("substation_trip_back_fed_top_speed", "the substation feeding the vehicle trips and its neighbours "
              "back-feed its stretch (N-1)", "top_speed", "faults.substation_trip_s",
              _SECTIONS + (("faults.substation_trip_backfeed", True),), (_RIDES_THROUGH,) + _common(),
              station_key="faults.substation_trip_station_m", min_substations=2),
)


# --------------------------------------------------------------------------- a train's faults (issue 24)

#: the car a one-car train fault hits: the middle car of a 3-car train (both its neighbours react), the last of 2
TRAIN_FAULT_CAR = 1

_TRAIN_RATED = Limit("coupler_within_rating", "==", True,
                     "the couplers carry what the fault puts on them within [coupler] tension_rating_n and "
                     "compression_rating_n")
_OTHERS_FLY = Limit("others_landing_speed_m_s", "<=", 5.5,
                    "the other cars fly on, their own drives and gap loops keep them levitated with a dead car "
                    "coupled between them (landing, if at all, where the trip brings them down)", none_holds=True)
_TRAIN_HOLDS = Limit("others_landing_speed_m_s", "<=", 5.5,
                     "every car flies on: the faulted car on its estimate of the dead sensor's gap, the others "
                     "unaffected (landing, if at all, where the trip brings them down)", none_holds=True)
_TRAIN_LANDS_AT_ONCE = Limit("landing_speed_m_s", ">=", 7.5,
                             "a car whose drives are off is unstable in heave, pitch and roll (physics.md): it lands "
                             "within a second, close to the speed of the fault")


def _train_common() -> tuple[Limit, ...]:
    """The single car's limits (:func:`_common`) on the train's worst car, and the couplers' rating."""
    return _common() + (_TRAIN_RATED,)


#: the train's catalogue (``maglev faults`` on a scenario with ``train.cars > 1``; the nominal run first). Each
#: row is :func:`~maglev_mj.metrics.train_fault_outcome`: every car's outcome (``car<i>_*``) and the train's worst
TRAIN_CASES: tuple[FaultCase, ...] = (
    FaultCase("train_nominal", "none (the train)", "", None, (),
              _train_common() + (Limit("trip_completed", "==", True, "every car does the trip"),)),
    FaultCase("car_drives_lost_cruise", f"car {TRAIN_FAULT_CAR}: every drive off (its inverters trip)", "cruise",
              "faults.power_off_s", (("train.fault_car", TRAIN_FAULT_CAR),),
              _train_common() + (_TRAIN_LANDS_AT_ONCE, _OTHERS_FLY)),
    FaultCase("car_gap_sensor_lost_curve", f"car {TRAIN_FAULT_CAR}: gap sensor 0 dead (reads 0)", "curve",
              "faults.gap_sensor_fault_s", (("train.fault_car", TRAIN_FAULT_CAR), ("faults.gap_sensor_mode", "dead"),
                                            ("faults.gap_sensor_index", 0)),
              _train_common() + (_HOLDS, _TRAIN_HOLDS)),
    FaultCase("train_power_off_cruise", "every car's drives off (the train's power lost)", "cruise",
              "faults.power_off_s", (("train.fault_car", -1),), _train_common() + (_TRAIN_LANDS_AT_ONCE,)),
    # the single car's slow-restart dip (dc_dip_slow_restart_cruise) on the whole train: every car's inverters block
    # and restart 0.5 s after, every car sets down; the train's one ATO (the lead's schedule and service recovery,
    # control/recovery.py) re-plans every car's reference from the slowed train, so the trip is done, late
    FaultCase("train_dc_dip_slow_restart_cruise", "every car's DC link dips to half for 100 ms, the protection "
              "blocks and restarts after 0.5 s; the service recovery on", "cruise", "faults.dc_sag_s",
              (("train.fault_car", -1), ("faults.dc_sag_fraction", 0.5), ("faults.dc_sag_duration_s", 0.1),
               ("inverter.undervoltage_trip_pu", 0.67), ("inverter.undervoltage_restart_s", 0.5),
               ("controller.recovery_speed_error_m_s", 0.5)),
              _train_common() + (_TRAIN_LANDS_AT_ONCE,),
              known_broken=(("peak_decel_along_g", _DIODES_BRAKE),
                            ("peak_wheel_weights", "the landing: for a moment one start-off wheel carries more than its "
                             "car's weight (1.04 of it)"))),
    # (until the vertical loop's anti-windup the restart on the wheels also swung the middle car's front out in yaw,
    # 29.6 mm, past the guidance wheels' travel, at 0.352 g across; its wheel then carried 1.26 of the weight)
)


def catalogue_for(params: Params) -> tuple[FaultCase, ...]:
    """The cases of ``params``' catalogue: :data:`TRAIN_CASES` for a train (``train.cars > 1``), else :data:`CASES`,
    each where the scenario has the substations it needs (:attr:`FaultCase.min_substations`: the test track's one
    has no neighbour to back-feed it)."""
    if params.train.cars > 1:
        return TRAIN_CASES
    return tuple(c for c in CASES if params.n_substations >= c.min_substations)


#: the scenario each catalogue's known breaks were measured on (and the tests hold them to): the shipped baseline,
#: and for :data:`TRAIN_CASES` three cars of it from 14 m (tests/test_train_faults.py)
CATALOGUED_ON = {"cars": ("baseline", {}), "train": ("baseline", {"train.cars": 3, "profile.start_station_m": 14.0})}
_NOT_PHYSICS = ("scenario", "stand", "name", "source")  # Params fields that do not change a fault run


def catalogue_reference(params: Params) -> tuple[str, dict]:
    """``(shipped scenario, overrides)`` that ``params``' catalogue's known breaks were measured on."""
    return CATALOGUED_ON["train" if params.train.cars > 1 else "cars"]


def catalogued_on(params: Params) -> str | None:
    """None if ``params`` are the scenario its catalogue's known breaks were measured on (:data:`CATALOGUED_ON`),
    else the first ``[section]`` in which they differ: the marks ``[as catalogued]`` and ``[not as catalogued]``
    then compare with the test vehicle's findings, not with this scenario's."""
    import dataclasses

    from ..params import load_scenario

    ref = load_scenario(*catalogue_reference(params))
    for f in dataclasses.fields(params):
        if f.name not in _NOT_PHYSICS and getattr(params, f.name) != getattr(ref, f.name):
            return f.name
    return None


def fault_cars(params: Params) -> list[int]:
    """The cars ``[faults]`` acts on (``train.fault_car``; -1: every car)."""
    f = params.train.fault_car
    return list(range(params.train.cars)) if f == -1 else [f]


def section_ahead_m(params: Params, station_m: float) -> float:
    """The middle of the first left-side section ahead of a vehicle centred at ``station_m`` whose switch-on
    is still due (it starts beyond the switched-on stretch), on ``params``' section map with stator sections."""
    import math as _m

    from ..guideway.stator import stator_map

    sm = stator_map(params, enabled=True)
    ls, off = float(sm.section_length_m), float(sm.offset_m[0])
    n = _m.floor((station_m + float(sm.span_hi_m) - off) / ls) + 1
    return (n + 0.5) * ls + off


def broken_limits(case: FaultCase, row: dict) -> list[Limit]:
    """The limits of ``case`` that ``row`` breaks."""
    return [lim for lim in case.limits if not lim.holds(row)]


def as_catalogued(case: FaultCase, row: dict) -> bool:
    """Whether ``row`` breaks what ``case`` knows and nothing else: every limit of ``known_broken``, and of
    ``known_broken_trip`` any (a row of a run shorter than the trip may not reach where those break)."""
    keys, known = {lim.key for lim in broken_limits(case, row)}, {k for k, _ in case.known_broken}
    return known <= keys <= known | {k for k, _ in case.known_broken_trip}


def _shown(value: Any) -> str:
    """A limit's or a row's value as a reader wants it: a float to 4 significant digits, anything else as is."""
    return f"{value:.4g}" if isinstance(value, float) else repr(value)


def check_limits(case: FaultCase, row: dict) -> list[str]:
    """The limits of ``case`` that ``row`` breaks, one line each (empty: all hold), e.g.
    ``peak_decel_along_g = 0.436, needs <= 0.35: why`` (floats to 4 significant digits)."""
    return [f"{lim.key} = {_shown(row.get(lim.key))}, needs {lim.op} {_shown(lim.value)}: {lim.why}"
            for lim in broken_limits(case, row)]


def outcome_line(row: dict) -> str:
    """One line for a finished case's row (:func:`run_case`): ``case: limits hold`` or the limits broken,
    each marked whether it is what the catalogue knows (``as_catalogued``: the case's known breaks, no other)."""
    text = "limits hold" if row.get("limits_hold") else row.get("limits_broken") or "limits broken"
    if not row.get("as_catalogued"):
        text += " [not as catalogued]"
    elif not row.get("limits_hold"):
        text += " [as catalogued]"
    return f"{row['case']}: {text}"


def fault_places(params: Params, channels: dict[str, np.ndarray]) -> dict[str, tuple[float, float]]:
    """Place name -> (time s, station m) in the nominal run's ``channels`` (a place the run never
    reaches is left out)."""
    t, x = np.asarray(channels["time_s"]), np.asarray(channels["station_m"])
    out: dict[str, tuple[float, float]] = {}
    k = peak_current(channels, slice(0, acceleration_end_index(channels)))  # the drag peak, not a curve's
    if k is not None:
        out["drag_peak"] = (float(t[k]), float(x[k]))
    k = acceleration_end_index(channels)
    out["top_speed"] = (float(t[k]), float(x[k]))
    cruise = np.flatnonzero(cruise_mask(channels, params.profile.v_max_m_s))
    if cruise.size:
        out["cruise"] = (float(t[cruise[0]]), float(x[cruise[0]]))
    curves = Alignment.from_params(params.track).curves()
    if curves:
        s = curves[0].from_m + curves[0].entry_clothoid_m
        reached = np.flatnonzero(x >= s)
        if reached.size:
            out["curve"] = (float(t[reached[0]]), float(x[reached[0]]))
    return out


def case_overrides(case: FaultCase, params: Params, fault_time_s: float) -> dict[str, Any]:
    """The overrides that give ``params`` the fault of ``case`` at ``fault_time_s`` (s): the case's own,
    a failed level of -1 made this inverter's top level, the case's time key set (a wayside case's
    station and a late switch are :func:`plan`'s, from the place's station)."""
    over = dict(case.overrides)
    if over.get("faults.inverter_failed_level") == -1:  # the top level of this inverter
        over["faults.inverter_failed_level"] = params.inverter.levels - 1
    if case.time_key is not None:
        over[case.time_key] = fault_time_s
    return over


def plan(params: Params, places: dict[str, tuple[float, float]], *, settle_s: float | None = None,
         cases: Sequence[FaultCase] = CASES) -> list[tuple[FaultCase, Params, float, float]]:
    """``(case, its parameters, fault time s, station m)`` for every case whose place the nominal
    run reached (the nominal case itself excluded). ``settle_s``: simulate only this long after
    the fault (default: the whole trip)."""
    jobs = []
    for case in cases:
        if case.nominal or case.where not in places:
            continue
        t_f, x_f = places[case.where]
        over = case_overrides(case, params, t_f)
        if case.station_key is not None:
            over[case.station_key] = section_ahead_m(params.replace(dict(case.overrides)), x_f)
        if case.late_s:
            over["faults.switch_late_m"] = case.late_s * params.profile.v_max_m_s
        if settle_s is not None:
            over["sim.duration_s"] = min(params.sim.duration_s, t_f + settle_s)
        jobs.append((case, params.replace(over, source=f"fault case {case.name}"), t_f, x_f))
    return jobs


#: the channels a case keeps for its figure (the rest is dropped in the worker)
PLOT_CHANNELS = ("time_s", "speed_m_s", "station_m", "lev_gap_mean_m", "lsm_gap_mean_m", "roll_rad", "pitch_rad",
                 "lateral_mean_m", "secondary_accel_x_m_s2", "secondary_accel_y_m_s2", "current_pu", "levitated")


def run_case(job: tuple[FaultCase, Params, float, float], *, runner: Callable | None = None) -> dict:
    """Run one planned case; returns ``{"row": ..., "channels": ...}`` (the row: :func:`fault_outcome`
    plus the case's name, fault, place and limit verdict; the channels: :data:`PLOT_CHANNELS`
    and the wheel forces summed by kind)."""
    case, params, t_f, x_f = job
    sim = simulation(params)
    ch, completed, reason = sim.run()
    return {"row": case_row(case, params, ch, fault_time_s=t_f, station_m=x_f, completed=completed, reason=reason),
            "channels": plot_channels(params, ch)}


def simulation(params: Params):
    """The closed loop of ``params``: a :class:`~maglev_mj.sim.Simulation`, or a train's
    :class:`~maglev_mj.train.TrainSimulation`."""
    if params.train.cars > 1:
        from ..train import TrainSimulation

        return TrainSimulation(params)
    from ..sim import Simulation

    return Simulation(params)


def plot_channels(params: Params, ch: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A case's figure channels (:data:`PLOT_CHANNELS`): a train's of its (first) faulted car."""
    if params.train.cars > 1:
        from ..channels import car_channels

        ch = car_channels(ch, max(params.train.fault_car, 0))
    return _plot_channels(ch)


def case_row(case: FaultCase, params: Params, channels: dict[str, np.ndarray], *, fault_time_s: float,
             station_m: float, completed: bool, reason: str | None) -> dict:
    """The catalogue row of ``case`` from its run's ``channels`` (time and station of the fault):
    :func:`~maglev_mj.metrics.fault_outcome`, the broken limits (``limits_hold``, ``limits_broken``)
    and whether the known ones broke and nothing else (``as_catalogued``: every one of ``known_broken``, and of
    ``known_broken_trip`` any, since a row of a shorter run may not reach where those break)."""
    if params.train.cars > 1:  # every car's outcome and the train's worst
        from ..train import car_params

        cars = [car_params(params, i) for i in range(params.train.cars)]
        out = train_fault_outcome(cars, channels, fault_cars=[] if case.nominal else fault_cars(params),
                                  fault_time_s=fault_time_s, completed=completed, reason=reason)
    else:
        out = fault_outcome(params, channels, fault_time_s=fault_time_s, completed=completed, reason=reason)
    row = {"case": case.name, "fault": case.fault, "where": case.where or "-", "fault_time_s": fault_time_s,
           "fault_station_m": station_m, **out, "stop_reason": reason}
    broken = check_limits(case, row)
    row["limits_hold"] = not broken
    row["limits_broken"] = "; ".join(broken)
    row["as_catalogued"] = as_catalogued(case, row)
    return row


def _plot_channels(ch: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    out = {k: np.asarray(ch[k]) for k in PLOT_CHANNELS if k in ch}
    for kind in ("start_off", "vertical_limit", "guidance"):  # names: wheel_force_n/[m<i>_]<kind>_<corner>
        pick = re.compile(rf"wheel_force_n/(m\d+_)?{kind}_")
        cols = [np.asarray(v) for k, v in ch.items() if pick.match(k)]
        if cols:
            out[f"wheel_{kind}_n"] = np.max(np.vstack(cols), axis=0)
    return out
