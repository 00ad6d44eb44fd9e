"""One rule for which contacts are active (issue 19, item 1) and the landing ramp.

* a time equal to a phase boundary, however its float was summed, is in the
  phase that starts there: the landing contact is active at its touch-down;
* the OCP's knots carry their phase index to the messages: knot 0 of a
  horizon that starts at a touch-down has the landing foot;
* on a stepped pipeline run every reference and every horizon knot satisfies
  the linear and angular Newton-Euler equations from its own message fields
  (computed here, not by the pipeline's code);
* a landing contact's normal force ramps in: 0 at the touch-down, at most
  (tau / T) of the total normal force tau [s] after it (``OcpSettings.landing_ramp_s`` = T).
"""

from __future__ import annotations

import numpy as np
import pytest

from centroidal_lpg.contacts import ContactPatch, ContactPhase, ContactSequence
from centroidal_lpg.ocp import OcpSettings
from wb_ik.swing import ContactInterval, ContactSchedule

G = 9.81
LEFT, RIGHT = np.array([0.0, 0.085, 0.0]), np.array([0.0, -0.085, 0.0])


def tenth_phases(count: int) -> ContactSequence:
    """``count`` phases of 0.1 s, the right sole in contact on the odd ones, on
    a new placement each time: it lands at 0.1, 0.3, ... s and lifts off at
    0.2, 0.4, ... s."""
    phases = []
    for index in range(count):
        contacts = (ContactPatch("left_sole", LEFT),)
        if index % 2:
            contacts += (ContactPatch("right_sole", RIGHT + [0.01 * index, 0.0, 0.0]),)
        phases.append(ContactPhase(0.1, contacts))
    return ContactSequence("talos", tuple(phases))


def test_a_time_at_a_float_summed_boundary_is_in_the_landing_phase():
    sequence = tenth_phases(84)
    boundary = float(np.cumsum([0.1] * 83)[-1])  # what a node or a tick sums to: 8.299999999999986
    assert boundary != 8.3 and float(np.cumsum([0.1] * 82)[-1]) != 8.2
    for touchdown, index in ((8.2, 82), (float(sum([0.1] * 82)), 82), (8.3, 83), (boundary, 83)):
        landing = index % 2 == 1
        phase = sequence.phase_at(touchdown)
        assert sequence.phase_index_at(touchdown) == index, touchdown
        assert ("right_sole" in phase.effectors) == landing
        interval = ContactSchedule(sequence).active("right_sole", touchdown)
        assert isinstance(interval, ContactInterval) == landing, touchdown
    # 1 ms before a touch-down is still the swing
    assert "right_sole" not in sequence.phase_at(8.299).effectors
    assert sequence.start_times[82] == pytest.approx(8.2, abs=1e-12)
    assert sequence.end_times[81] == sequence.start_times[82]  # the same float, not re-summed


def test_landing_fractions_grow_from_the_touch_down():
    sequence = tenth_phases(4)
    assert sequence.landing_fractions(1, 0.1, 0.1) == {"right_sole": 0.0}
    assert sequence.landing_fractions(1, 0.15, 0.1)["right_sole"] == pytest.approx(0.5)
    assert sequence.landing_fractions(1, 0.1999999, 0.1) == {}  # within the tolerance of the ramp's end
    assert sequence.landing_fractions(0, 0.0, 0.1) == {}  # the initial contacts do not ramp
    assert sequence.landing_fractions(1, 0.1, 0.0) == {}


# --- the receding horizon and its messages ----------------------------------------------

@pytest.fixture(scope="module")
def short_plan(tmp_path_factory):
    fixtures = pytest.importorskip("pipeline_fixtures")
    from centroidal_lpg.scenario import load_scenario

    path = tmp_path_factory.mktemp("plan") / "two_steps.yaml"
    path.write_text(fixtures.SHORT_PLAN)
    return load_scenario(str(path)).sequence


def test_horizon_knot_0_at_a_touch_down_has_the_landing_foot(short_plan):
    cv = pytest.importorskip("centroidal_lpg.nodes.conversions")
    from centroidal_lpg.mpc import RecedingHorizon
    from centroidal_lpg.robot import load_robot

    robot = load_robot("talos")
    mpc = RecedingHorizon(robot, OcpSettings(), 1.0)
    mpc.set_sequence(short_plan)
    touchdown = float(np.cumsum([0.1] * 8)[-1])  # 0.7999999999999999: the right sole lands at 0.8 s
    assert short_plan.phase_at(touchdown).effectors == ("left_sole", "right_sole")
    for t in np.arange(0.0, 0.75, 0.1):
        assert mpc.step(float(t)).ok
    result = mpc.step(touchdown)
    assert result.ok
    msg = cv.trajectory_to_msg(result.trajectory, short_plan, robot.config, 0.0, "world")
    first = msg.knots[0]
    assert sorted(c.effector for c in first.contacts) == ["left_sole", "right_sole"]
    residual = _newton_euler(first, robot.mass)
    assert max(residual) < 1e-6 * robot.mass * G
    # the landing foot's force ramps in from 0 at its touch-down
    right = next(c for c in first.contacts if c.effector == "right_sole")
    assert abs(right.wrench.force.z) < 1e-6 * robot.mass * G


def _xyz(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z])


def _newton_euler(state, mass: float) -> tuple[float, float]:
    """|m (c'' - g) - sum f| [N] and |dL/dt - sum (p - c) x f| [N m] of a
    CentroidalState message, from its own fields (point forces: tau = 0)."""
    com, acceleration = _xyz(state.com), _xyz(state.com_acceleration)
    force, torque = np.zeros(3), np.zeros(3)
    for contact in state.contacts:
        for point in contact.points:
            f = _xyz(point.force)
            force += f
            torque += np.cross(_xyz(point.position) - com, f)
    linear = np.linalg.norm(mass * (acceleration - np.array([0.0, 0.0, -G])) - force)
    angular = np.linalg.norm(_xyz(state.angular_momentum_rate) - torque)
    return float(linear), float(angular)


# --- a stepped pipeline run at 100 Hz ------------------------------------------------------

RATE = 100.0


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    fixtures = pytest.importorskip("pipeline_fixtures")
    from centroidal_lpg.run import RunOptions, SteppedPipeline

    folder = tmp_path_factory.mktemp("timing")
    plan = folder / "two_steps.yaml"
    plan.write_text(fixtures.SHORT_PLAN)
    options = RunOptions(scenario=str(plan), rate=RATE, horizon=1.0, bag=str(folder / "bag"),
                         domain_id=fixtures.domain_id_for(86), compiled=True)
    with SteppedPipeline(options, with_ik=False) as pipeline:
        sequence = pipeline.submit_scenario(str(plan))
        pipeline.run_plan(progress=False)
        bag = pipeline.close()
    from centroidal_lpg.bag.reader import read_messages

    data = read_messages(bag, ["/centroidal_reference", "/centroidal_trajectory"])
    return sequence, [m for _, m in data["/centroidal_reference"]], [m for _, m in data["/centroidal_trajectory"]]


@pytest.mark.ros
def test_every_reference_and_knot_satisfies_newton_euler(recorded):
    from centroidal_lpg.robot import load_robot

    sequence, references, horizons = recorded
    mass = load_robot("talos").mass
    states = references + [knot for horizon in horizons for knot in horizon.knots]
    assert len(references) == int(np.floor(sequence.duration * RATE + 1e-9)) + 1
    residuals = np.array([_newton_euler(state, mass) for state in states])
    assert residuals[:, 0].max() <= 1e-6 * mass * G  # [N]
    assert residuals[:, 1].max() <= 1e-6 * mass * G * 1.0  # [N m]: m g times 1 m


@pytest.mark.ros
def test_a_landing_contact_ramps_in(recorded):
    sequence, references, _ = recorded
    ramp = OcpSettings().landing_ramp_s
    start = references[0].header.stamp.sec + references[0].header.stamp.nanosec * 1e-9
    landings = [(name, since) for index in range(1, len(sequence.phases))
                for name, since in sequence.touchdown_times[index].items()
                if since == sequence.start_times[index]]
    assert len(landings) == 2
    for name, touchdown in landings:
        normals = []
        for msg in references:
            tau = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 - start - touchdown
            if -1e-6 < tau < ramp + 1e-6:
                contact = {c.effector: c for c in msg.contacts}[name]  # in contact from its touch-down on
                total = sum(c.wrench.force.z for c in msg.contacts)
                normals.append((tau, contact.wrench.force.z, total))
        assert len(normals) == round(ramp * RATE) + 1
        taus, landing, total = np.array(normals).T
        assert abs(landing[0]) < 1e-6 * total[0]  # nothing at the touch-down
        # the stated bound: at most tau / T of the total normal force during the ramp
        inside = taus < ramp - 1e-6
        assert np.all(landing[inside] <= taus[inside] / ramp * total[inside] + 1e-6 * total[inside])
        # so it rises, by steps of at most dt / T of the total normal force while it ramps
        steps = np.diff(landing[:-1])
        assert np.all(steps > 0.0)
        assert steps.max() <= total.max() / (ramp * RATE)
