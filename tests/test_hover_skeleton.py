"""One hover skeleton: the hover, wing co-design and articulated (passive pitch, actuator) problems are subclasses of
flapopt.design.skeleton.HoverSkeleton and share its declarations as objects; the batch factories' parameter_info is
generated from the declared ranges; a new problem class of ~20 lines plugs in and solves."""

from __future__ import annotations

import importlib.util
import inspect
import math
import pathlib
import types

import casadi as ca
import numpy as np
import pytest

from flapopt.design import declarations, hover, skeleton, wing_design
from flapopt.design.actuator_codesign import ActuatorCodesignProblem
from flapopt.design.declarations import DESIGN_BOUNDS, PARAMETER_RANGES, PARAMETERS
from flapopt.design.hover import HoverProblem, HoverSpec
from flapopt.design.passive_pitch import ArticulatedHover, PassivePitchProblem, PassivePitchSpec
from flapopt.design.skeleton import HARMONIC_GUESS, HARMONIC_VARIABLES, HarmonicKinematics, HoverSkeleton, Loads
from flapopt.design.wing_design import WingDesignProblem
from flapopt.errors import InputError
from flapopt.model.constants import UP_INERTIAL
from flapopt.model.wing_model import WingModel

ROOT = pathlib.Path(__file__).resolve().parents[1]
CLASSES = (HoverProblem, WingDesignProblem, ArticulatedHover, PassivePitchProblem, ActuatorCodesignProblem)


def _script(name: str):
    spec = importlib.util.spec_from_file_location(f"skeleton_test_{name}", ROOT / "problems" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_problems_are_subclasses_of_one_skeleton_that_they_do_not_redeclare():
    for cls in CLASSES:
        assert issubclass(cls, HoverSkeleton), cls
        # the template (flier → kinematics → wing → lift = weight → limits → objective → periodic), the lift, the
        # objective, the parameters and the solve contract are the skeleton's own functions in every class
        for name in ("_declare", "_declare_lift", "_declare_objective", "parameters", "_start_vector",
                     "lift_to_weight_nlp"):
            assert getattr(cls, name) is getattr(HoverSkeleton, name), (cls, name)
        assert cls.solve is HoverSkeleton.solve or cls is HoverProblem, cls
    # one recheck default: success includes the problem's own checks unless a caller opts out
    assert inspect.signature(HoverSkeleton.solve).parameters["recheck"].default is True
    # HoverProblem.solve only adds the ω₁ keyword and hands everything else on
    assert set(inspect.signature(HoverProblem.solve).parameters) == {"self", "start", "natural_frequency", "fix",
                                                                      "options"}


def test_the_objective_registry_and_the_kinematics_declarations_are_shared_objects():
    assert hover.OBJECTIVES is wing_design.OBJECTIVES is skeleton.WING_POWER_OBJECTIVES
    assert set(skeleton.WING_POWER_OBJECTIVES) <= set(skeleton.OBJECTIVES)
    from flapopt.design import actuator_codesign
    assert {m for _, m in actuator_codesign.MEASURES.values()} <= set(skeleton.OBJECTIVES)
    # the harmonic variables are declared once; every family that prescribes an angle uses those objects
    hp = HoverProblem(intervals=4)
    assert isinstance(hp.family, HarmonicKinematics)
    assert all(a is b for a, b in zip(hp.family.variables, HARMONIC_VARIABLES, strict=True))
    pp = PassivePitchProblem(spec=PassivePitchSpec(elastic=False, deviation=True), intervals=4)
    assert [v.name for v in pp.family.variables] == ["roll_amplitude", "deviation_amplitude", "deviation_phase"]
    assert all(v in HARMONIC_VARIABLES for v in pp.family.variables)
    # one default guess: the declared guesses are HARMONIC_GUESS, and so is the hover start
    for problem in (hp, pp):
        for v in problem.family.variables:
            assert float(np.ravel(problem.ocp.declared(v.name).guess)[0]) == HARMONIC_GUESS[v.name]
    assert HoverProblem.start_kinematics["pitch_amplitude"] == HARMONIC_GUESS["pitch_amplitude"]
    # one start convention: the kinematics are keywords whose None means the class's start_kinematics
    for cls in (HoverProblem, WingDesignProblem, PassivePitchProblem):
        sig = inspect.signature(cls.start).parameters
        for name in HARMONIC_GUESS:
            assert sig[name].default is None, (cls, name)
        assert set(cls.start_kinematics) >= set(HARMONIC_GUESS)


def test_the_output_names_agree_and_the_shared_checks_answer_alike():
    hp = HoverProblem(intervals=4)
    pp = PassivePitchProblem(spec=PassivePitchSpec(elastic=False), intervals=4)
    for problem in (hp, pp):
        assert {"power_aero", "vertical_force"} <= set(problem.ocp.outputs), problem.name
        assert "aero_power" not in problem.ocp.outputs
        with pytest.raises(InputError, match="unknown parameter"):
            problem.parameters(span=1.0)
        with pytest.raises(InputError, match="fix= takes the static variables"):
            problem.solve(fix={"q": 0.0})


def test_the_batch_parameter_info_is_generated_from_the_declared_ranges():
    def assert_rule(rule, bounds, unit=""):
        assert rule["type"] == "number" and (rule["ge"], rule["le"]) == tuple(bounds)
        assert rule.get("unit", "") == unit

    hover_power, passive, design, actuator = (_script(n) for n in ("hover_power", "passive_pitch", "wing_design",
                                                                    "actuator_codesign"))
    batch_names = {"frequency_hz": "frequency_hz", "body_mass_kg": "body_mass", "damping_ratio": "damping_ratio",
                   "strain_limit_factor": "strain_limit_factor", "deflection_limit": "deflection_limit"}
    for mod, cls in ((hover_power, hover_power._BatchHover), (passive, passive._BatchPassivePitch),
                     (design, design._BatchWingDesign), (actuator, actuator._BatchActuator)):
        assert set(cls.parameter_info) == set(cls.parameters)
        for name, rule in cls.parameter_info.items():
            if name in batch_names:
                q = PARAMETERS[batch_names[name]]
                assert_rule(rule, q.bounds, q.unit)
        assert mod.FIXED_INFO["intervals"] == declarations.grid_rules((2, 2000), (1, 9))["intervals"]
    # the design variables a batch may fix: the specs' own default bounds
    assert_rule(hover_power._BatchHover.parameter_info["natural_frequency_hz"], HoverSpec().natural_frequency_bounds_hz,
                "Hz")
    assert_rule(passive._BatchPassivePitch.parameter_info["hinge_stiffness_Nm_per_rad"],
                PassivePitchSpec().hinge_stiffness_bounds, "N·m/rad")
    assert_rule(actuator._BatchActuator.parameter_info["transmission_rad_per_m"],
                actuator.ActuatorSpec().linear.transmission_bounds, "rad/m")
    assert hover_power.FIXED_INFO["objective"]["choices"] == list(hover.OBJECTIVES)
    # ... and the built problems declare exactly these ranges
    hp = HoverProblem(intervals=4)
    for name in ("body_mass", "frequency_hz", "damping_ratio"):
        d = hp.ocp.declared(name)
        assert (float(d.lower[0]), float(d.upper[0])) == PARAMETER_RANGES[name], name
    f1 = hp.ocp.declared("natural_frequency")
    assert (f1.lower[0] / 2 / math.pi, f1.upper[0] / 2 / math.pi) == pytest.approx(
        DESIGN_BOUNDS["natural_frequency_hz"].bounds, rel=1e-15)
    # the fuselage and the whole flier share one mass range; the ω₁ rule gives 1–500 Hz at 25 Hz
    assert PARAMETER_RANGES["fuselage_mass"] == PARAMETER_RANGES["body_mass"] == declarations.MASS_RANGE_KG
    assert declarations.natural_frequency_bounds_hz(25.0) == DESIGN_BOUNDS["natural_frequency_hz"].bounds
    with pytest.raises(InputError, match="not a declared range"):
        declarations.batch_parameter_info(x="span")


class RigidPeakHover(HoverSkeleton):
    """A new problem in ~20 lines: the rigid hawkmoth wing, harmonic kinematics, minimum peak power."""

    name = "rigid peak hover"
    objective_weights = {"peak": 1.0}

    def __init__(self, intervals: int = 12):
        wing = self._setup_insect(None, types.SimpleNamespace(elastic=False))
        self.model = WingModel(wing, self.insect.coefficients)
        self.family = HarmonicKinematics(math.pi / 2, math.pi / 4)
        self._build(intervals, 3)

    def _declare_wing(self, ocp, flier, angles) -> Loads:
        th, dth, ddth = angles
        e = ca.SX(0, 1)
        out = self.model.function(theta=th, dtheta=dth, ddtheta=ddth, q=e, dq=e, omega_n=e, zeta=e)
        ocp.output("power", out["p_total"], unit="W")
        return Loads(out["p_total"], ca.dot(out["force_inertial"], ca.DM(UP_INERTIAL)), flier.mass)

    def start(self, *, parameters=None, **kinematics):
        pars = self.parameters(**(parameters or {}))
        guess = self.family.guess(self._start_values(**kinematics), pars["frequency_hz"])
        return self._start_vector(guess, pars, consistent=False)

    def recheck(self, sol, **options):
        sol.add_check("lift", abs(self.lift_to_weight_nlp(sol) - 1.0) <= 1e-8)
        return {}


def test_a_new_problem_class_plugs_into_the_skeleton_and_solves():
    prob = RigidPeakHover()
    sol = prob.solve()
    assert sol.success and sol.checks["lift"]["passed"], sol.reasons
    assert "peak_power" in sol.variables and sol.summary["power_rms_W"] == prob.power_rms_nlp(sol)
    kin = prob.kinematics_of(sol)
    assert kin.frequency == 25.0 and abs(sol.variables["roll_amplitude"]) <= math.pi / 2 * (1 + 1e-9)
    # the same declarations as HoverProblem's rigid wing with the peak objective: the same NLP, the same optimum
    ref = HoverProblem(spec=HoverSpec(elastic=False, objective="peak"), intervals=12)
    r = ref.solve(recheck=False)
    assert sol.objective == pytest.approx(r.objective, rel=1e-10)
    assert sol.iterations == r.iterations
    # and minimising the peak gives a lower peak than minimising the RMS (the registry's measures differ)
    rms = HoverProblem(spec=HoverSpec(elastic=False), intervals=12).solve(recheck=False)
    peak_of_rms = max(abs(p) for p in rms.sample("power")[1])
    assert sol.variables["peak_power"] <= peak_of_rms * (1 + 1e-9)
