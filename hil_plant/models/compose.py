"""A model from a rig's equations and the effects attached to them.

A rig writes its derivative and outputs once, as plain Python templates that call its *sites* by
name: ``opening = site_valve_opening(opening, p)``, ``k = site_port_stiffness(k, p_in, p)``. A site
is a place in the equations where an unmodelled effect may act (valve opening, supply pressure, port
stiffness, leakage, friction, load flow, ...); the rig gives each site its identity form, the
equations as the paper writes them. :func:`compose` binds every site to the form of the effect
attached there, or to its identity, and compiles the copies with numba (the mechanism the solver
uses to bind a model into its step, ``hil_plant.solver.rosenbrock``): the bare rig is the templates
with identities, which numba inlines, so it costs what hand-written equations cost.

An effect's form is a template too (``hil_plant.effects``). It reads its own parameters and states
through global names that :func:`compose` binds to their positions: an effect's parameters are
appended after the rig's (a parameter dataclass made here, subclassing the rig's), its states after
the rig's (the rig's own state indices never move), its extra inputs after the rig's inputs. A site's
rig-specific quantities (the parameter index of a resistance the form scales, the state index of a
speed) are bound the same way, from the rig's :class:`Site` declaration.

Every effect parameter has a null value at which the effect is absent; composed at their null
values, a model gives the bare rig's trajectory (tests hold every effect to it).

Declarations are keyword-only, so that they read as the physics: a rig gives each parameter of an
effect a :class:`Span` (``Span(null=0, low=0, high=100, fit=(0, 30), probes=(1, 4))``) and the
effect's module turns it into an :class:`EffectParam` under its role (:func:`param`). Bindings are
checked: a form that reads a role (``p[STIC_EXCESS]``) which neither the attachment nor a site of
the rig binds is refused with the role, the effect and the rig named; it would read ``p[0]``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from hil_plant.errors import ConfigError
from hil_plant.models.base import FloatArray, ModelParams, PlantModel

__all__ = [
    "Attachment",
    "Balance",
    "CompositionError",
    "EffectInput",
    "EffectLibrary",
    "EffectParam",
    "EffectState",
    "Site",
    "Span",
    "Template",
    "compose",
    "copy_function",
    "param",
]


def copy_function(template: Any, name: str, bindings: Mapping[str, Any]) -> Any:
    """A copy of the plain function ``template`` named ``name``, whose globals are the template's
    module globals with ``bindings`` on top (numba freezes them as compile-time constants)."""
    code = template.__code__.replace(co_name=name, co_qualname=name)
    namespace = dict(template.__globals__)
    namespace.update(bindings)
    function = types.FunctionType(code, namespace, name, template.__defaults__)
    function.__qualname__ = name
    function.__module__ = template.__module__
    function.__doc__ = template.__doc__
    return function


class CompositionError(ConfigError, ValueError):
    """A rig and its effects that cannot be composed: a site missing or taken twice, a role of a
    form bound to nothing (``where`` names the rig)."""


@dataclass(frozen=True, kw_only=True)
class Span:
    """The values one effect parameter takes, as the physics reads them: ``null`` (the effect
    absent), the physical range ``low``..``high`` (configs and faults are checked against it), and
    how the diagnosis searches it: ``fit`` (low, high) where it searches a narrower range than the
    physical one, the ``probes`` its screen simulates, where a shape ``start``\\s, whether it is fitted
    in log space (``log``), and the ``tolerance``, the change from null that ordinary spread explains.
    A constant of a form (never fitted) gives ``null``, ``low`` and ``high`` only.

    Numbers are kept as floats: ``Span(null=0, low=0, high=100)`` is ``0.0 .. 100.0``.
    """

    null: float
    low: float
    high: float
    fit: tuple[float, float] | None = None
    probes: tuple[float, ...] = ()
    start: float | None = None
    log: bool = False
    tolerance: float = 0.0

    def __post_init__(self) -> None:
        for name in ("null", "low", "high", "tolerance"):
            object.__setattr__(self, name, float(getattr(self, name)))
        if self.fit is not None:
            object.__setattr__(self, "fit", (float(self.fit[0]), float(self.fit[1])))
        object.__setattr__(self, "probes", tuple(float(v) for v in self.probes))
        if self.start is not None:
            object.__setattr__(self, "start", float(self.start))


@dataclass(frozen=True, kw_only=True)
class EffectParam:
    """One parameter of an effect, declared once: its physical range and how the diagnosis fits it.

    ``role`` is the global name the effect's form reads it by; ``name`` the field of the composed
    parameters (SI unit or the rig's unit in the name). ``null``: the effect is absent. ``low``/
    ``high``: the physically meaningful range (config and fault values are checked against it);
    ``fit_low``/``fit_high``: the range the diagnosis searches (default: the physical range).
    ``probes``, ``start``, ``log``, ``magnitude``, ``tolerance``: see ``hil_plant.gap.effects.FitParam``.
    ``fitted=False``: a switch or constant of the form, never fitted (a piston count, a flag).
    ``only_with``: a shape that shapes one alternative form alone (a bristle stiffness), named by
    that form's magnitude; the other forms are screened and fitted without it.
    An effect module makes them with :func:`param` from a rig's :class:`Span`.
    """

    role: str
    name: str
    unit: str
    null: float
    low: float
    high: float
    fit_low: float | None = None
    fit_high: float | None = None
    probes: tuple[float, ...] = ()
    start: float | None = None
    log: bool = False
    magnitude: bool = True
    tolerance: float = 0.0
    fitted: bool = True
    boolean: bool = False
    # a shape of one of an effect's alternative forms only: that form's magnitude (its ``name``)
    only_with: str | None = None


def param(
    *,
    role: str,
    name: str,
    unit: str,
    span: Span,
    magnitude: bool = True,
    fitted: bool = True,
    boolean: bool = False,
    only_with: str | None = None,
) -> EffectParam:
    """The declaration of the parameter an effect's form reads as ``role``, under the rig's field
    ``name`` and ``unit``, taking the values of ``span``; ``magnitude=False`` for a shape (a
    Stribeck speed), ``fitted=False`` for a constant of the form."""
    fit_low, fit_high = span.fit if span.fit is not None else (None, None)
    return EffectParam(
        role=role,
        name=name,
        unit=unit,
        null=span.null,
        low=span.low,
        high=span.high,
        fit_low=fit_low,
        fit_high=fit_high,
        probes=span.probes,
        start=span.start,
        log=span.log,
        magnitude=magnitude,
        tolerance=span.tolerance,
        fitted=fitted,
        boolean=boolean,
        only_with=only_with,
    )


@dataclass(frozen=True, kw_only=True)
class EffectState:
    """A state an effect adds: its name, typical magnitude, lower bound, whether steady_state solves
    for it, and its value at the start (a constant, or a rig state it starts equal to)."""

    role: str
    name: str
    scale: float
    lower: float = -math.inf
    steady_free: bool = True
    initial: float = 0.0
    initial_from: str | None = None  # a rig state's name: start at its value


@dataclass(frozen=True, kw_only=True)
class Balance:
    """A force an effect's state carries that a drive at rest holds: a piston stuck on its seals has
    their bristles bent by whatever net force the chambers put on it. At a run's first sample that
    state starts at the value that holds the rig state ``steadied`` (a speed's role) steady, within
    ``limit(x, p, index)`` of zero (the most it carries before the drive slides). The state's own
    equation cannot say it there: at rest the bristles' rate is zero whatever their force, and a
    guess a newton off sets a drive that the log shows creeping at breakaway moving in its first
    second. ``sliding(x, p, index)``, where given: the state's value while the drive slides (a
    hysteresis state at its sliding value), nan where it does not, and the state is balanced."""

    state: str  # the effect state's role
    steadied: str  # the role of the rig state whose rate it zeroes
    limit: Callable[[FloatArray, FloatArray, Mapping[str, int]], float]
    sliding: Callable[[FloatArray, FloatArray, Mapping[str, int]], float] | None = None


@dataclass(frozen=True, kw_only=True)
class EffectInput:
    """An input an effect adds (a logged reference signal): name, default and accepted range."""

    role: str
    name: str
    default: float
    low: float
    high: float


@dataclass(frozen=True, kw_only=True)
class Attachment:
    """One effect attached to one rig: its form at each site it replaces, its parameters, states
    and inputs, and what the diagnosis needs of it. An effect module's ``attach(...)`` makes it.

    ``forms``: site name -> the effect's template for that site (same signature as the site).
    ``roles``: the global names the effect's forms read positions by (``Effect.roles``), every one
    of which a composition must bind (an attachment without them: the forms' integer placeholders).
    ``jacobian``: column (a state name) -> the derivatives (state names) that may depend on it, added
    to the rig's declared sparsity (a state of an effect not attached is left out). ``clock``: the
    form reads the shared time state (``CLOCK``), added once for every attachment that asks.
    ``prepare``: makes the effect's states consistent with the rig's at the start of a fit window,
    ``prepare(x, p, index, *helpers)`` with ``index`` mapping the roles to positions and
    ``helpers`` the composed model's compiled functions of those names (the rig's template's, such
    as ``valve_port_flows``). ``balances``: its states that start a run holding a force
    (:class:`Balance`).
    """

    effect_id: str
    forms: Mapping[str, Callable[..., Any]]
    roles: tuple[str, ...] = ()
    params: tuple[EffectParam, ...] = ()
    states: tuple[EffectState, ...] = ()
    inputs: tuple[EffectInput, ...] = ()
    jacobian: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    clock: bool = False
    prepare: Callable[..., None] | None = None
    helpers: tuple[str, ...] = ()
    balances: tuple[Balance, ...] = ()
    # how the diagnosis screens it: "grid" simulates each probe on its own (an effect non-linear in
    # its magnitude); "linear" superposes the probes' changes (ripples: a cos + b sin)
    screen: str = "grid"
    # the magnitudes are alternative mechanisms, fitted one at a time (hil_plant.gap.effects)
    alternatives: bool = False
    # False for a rig element a config switches on (a drive's cross-port reliefs): composed into
    # the rig's models like any effect, never screened or fitted as a missing one
    candidate: bool = True


@dataclass(frozen=True)
class Site:
    """A place in a rig's equations where an effect may act: its identity form and the rig's
    quantities an effect's form there may read (global name -> the rig parameter's or state's name)."""

    name: str
    identity: Callable[..., Any]
    params: Mapping[str, str] = field(default_factory=dict)
    states: Mapping[str, str] = field(default_factory=dict)
    # a chained site takes any number of effects (each writes its own states' derivatives); every
    # other site takes one
    chain: bool = False


def _chain_template(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    chain_first(x, u, p, dxdt)
    chain_rest(x, u, p, dxdt)


def _clock_template(x: FloatArray, u: FloatArray, p: FloatArray, dxdt: FloatArray) -> None:
    dxdt[CLOCK] = 1.0


# bound per composition (copy_function): the two halves of a chain, the clock's state index
chain_first: Any = None
chain_rest: Any = None
CLOCK = 0


@dataclass(frozen=True)
class Template:
    """A rig's equations as templates over its sites, with the rest of its model description.

    ``base`` is the rig's PlantModel minus the compiled functions (its names, scales, sparsity and
    initial guess); ``functions`` the templates to compile (``derivative``, ``outputs`` and any
    helper the effects' ``prepare`` may call), each calling sites and one another by name.
    """

    base: PlantModel
    sites: tuple[Site, ...]
    functions: Mapping[str, Callable[..., Any]]


@dataclass(frozen=True)
class ComposedModel:
    """A composed model and what was bound to build it."""

    model: PlantModel
    attachments: tuple[Attachment, ...]
    # role -> parameter, state or input position, of the effects' and the sites' rig quantities
    index: Mapping[str, int]
    functions: Mapping[str, Any]  # the compiled templates by name
    prepare_state: Callable[[FloatArray, FloatArray], None]
    # (x, u, p): the attachments' balanced states set in x at a run's first state (``Balance``)
    balance_start: Callable[[FloatArray, FloatArray, FloatArray], None]


def _signature(name: str, attachments: Sequence[Attachment]) -> str:
    digest = hashlib.sha256(name.encode())
    for attachment in attachments:
        digest.update(attachment.effect_id.encode())
    return digest.hexdigest()[:10]


def _params_type(base: type[ModelParams], params: Sequence[EffectParam], name: str) -> type[ModelParams]:
    if not params:
        return base
    fields = [
        (param.name, bool if param.boolean else float, bool(param.null) if param.boolean else param.null)
        for param in params
    ]
    bounds = {**base.BOUNDS, **{p.name: (p.low, p.high) for p in params if not p.boolean}}
    made = dataclasses.make_dataclass(name, fields, bases=(base,), frozen=True, namespace={"BOUNDS": bounds})
    made.__module__ = base.__module__
    made.__doc__ = f"{base.__name__} plus the parameters of the effects attached (every default is null)."
    return made


def _chained(forms: Sequence[Any], name: str, bindings: Mapping[str, Any], made: list[Any]) -> Any:
    """One form, or a template that calls each of ``forms`` in order (a chained site); the copies
    it compiles are appended to ``made`` (they must see the sites and helpers by name too)."""
    if len(forms) == 1:
        return forms[0]
    first_copy = copy_function(forms[0], f"{name}_0", bindings)
    rest_copy = copy_function(_chained(forms[1:], f"{name}_r", bindings, made), f"{name}_r", bindings)
    made += [first_copy, rest_copy]
    return copy_function(
        _chain_template,
        name,
        {"chain_first": njit(cache=False)(first_copy), "chain_rest": njit(cache=False)(rest_copy)},
    )


def _check_sites(template: Template, attachments: Sequence[Attachment]) -> None:
    """Every form at a site the rig has, and one effect at each site that takes one."""
    rig = template.base.name
    sites = {site.name: site for site in template.sites}
    taken: dict[str, str] = {}
    for attachment in attachments:
        for site_name in attachment.forms:
            if site_name not in sites:
                raise CompositionError(
                    f"rig {rig}", f"effect {attachment.effect_id}: rig {rig} has no site {site_name!r}"
                )
            if site_name in taken and not sites[site_name].chain:
                raise CompositionError(
                    f"rig {rig}",
                    f"site {site_name!r} of rig {rig} takes one effect: "
                    f"{taken[site_name]} and {attachment.effect_id} both attach there",
                )
            taken[site_name] = attachment.effect_id


def _read_globals(code: types.CodeType) -> set[str]:
    """The global names a function's code reads, its nested functions' included."""
    names = set(code.co_names)
    for constant in code.co_consts:
        if isinstance(constant, types.CodeType):
            names |= _read_globals(constant)
    return names


def _roles(attachment: Attachment, form: Callable[..., Any]) -> set[str]:
    """The roles ``form`` reads: the attachment's declared ones, or, for an attachment that declares
    none, the integer placeholders of the form's module it reads (``STIC_EXCESS = 0``)."""
    read = _read_globals(form.__code__)
    if attachment.roles:
        return read & set(attachment.roles)
    placeholders = form.__globals__
    return {n for n in read if n.isupper() and type(placeholders.get(n)) is int}


def _check_bindings(rig: str, attachments: Sequence[Attachment], bindings: Mapping[str, int]) -> None:
    """Every role a form reads is bound (else it would read position 0 of whatever it indexes),
    and every role an attachment declares is one its effect's forms read (a misspelt role)."""
    for attachment in attachments:
        declared = [
            *(p.role for p in attachment.params),
            *(s.role for s in attachment.states),
            *(i.role for i in attachment.inputs),
        ]
        stray = [role for role in declared if attachment.roles and role not in attachment.roles]
        if stray:
            raise CompositionError(
                f"rig {rig}",
                f"effect {attachment.effect_id} declares the role {stray[0]!r}, which its forms never "
                f"read (its roles: {', '.join(attachment.roles)})",
            )
        for site_name, form in attachment.forms.items():
            unbound = sorted(_roles(attachment, form) - set(bindings))
            if unbound:
                raise CompositionError(
                    f"rig {rig}",
                    f"effect {attachment.effect_id}'s form at site {site_name!r} reads the role "
                    f"{unbound[0]!r}, which rig {rig} binds to nothing: no parameter, state or input "
                    "of the effect has that role and no site of the rig names it",
                )


@dataclass
class _Layout:
    """The composed model's states, inputs and parameters: the rig's, then the effects' in the
    attachments' order, with every effect role's position (``index``)."""

    index: dict[str, int]
    params: list[EffectParam]
    state_names: list[str]
    scales: list[float]
    lower: list[float]
    steady_free: list[bool]
    # each added state's start: a constant, or the position of the rig state it starts equal to
    initial: list[tuple[float, int | None]]
    input_names: list[str]
    defaults: list[float]
    limits: list[tuple[float, float]]


def _add_state(layout: _Layout, role: str, state: EffectState, source: int | None) -> None:
    layout.index[role] = len(layout.state_names)
    layout.state_names.append(state.name)
    layout.scales.append(state.scale)
    layout.lower.append(state.lower)
    layout.steady_free.append(state.steady_free)
    layout.initial.append((state.initial, source))


def _layout(base: PlantModel, attachments: Sequence[Attachment]) -> _Layout:
    field_names = base.params_type.field_names()
    params = [param for attachment in attachments for param in attachment.params]
    layout = _Layout(
        index={param.role: len(field_names) + k for k, param in enumerate(params)},
        params=params,
        state_names=list(base.state_names),
        scales=list(base.state_scales),
        lower=list(base.state_lower_bounds) or [-math.inf] * len(base.state_names),
        steady_free=list(base.steady_free),
        initial=[],
        input_names=list(base.input_names),
        defaults=list(base.input_defaults),
        limits=list(base.input_limits),
    )
    clock = EffectState(role="CLOCK", name="time_s", scale=1.0, steady_free=False)
    for attachment in attachments:
        if attachment.clock and "CLOCK" not in layout.index:
            _add_state(layout, "CLOCK", clock, None)
        for state in attachment.states:
            source = base.state_names.index(state.initial_from) if state.initial_from else None
            _add_state(layout, state.role, state, source)
    for attachment in attachments:
        for extra in attachment.inputs:
            layout.index[extra.role] = len(layout.input_names)
            layout.input_names.append(extra.name)
            layout.defaults.append(extra.default)
            layout.limits.append((extra.low, extra.high))
    return layout


def _jacobian_rows(
    base: PlantModel, state_names: Sequence[str], attachments: Sequence[Attachment]
) -> tuple[tuple[int, ...], ...]:
    """The rig's sparsity (dense where it declares none) with the effects' dependencies added."""
    n_base = len(base.state_names)
    rows = [set(r) for r in base.jacobian_rows] or [set(range(n_base)) for _ in range(n_base)]
    rows += [set() for _ in range(len(state_names) - len(rows))]
    for attachment in attachments:
        # a column or dependency of another effect's state counts only where that effect is attached
        for column, depends in attachment.jacobian.items():
            if column in state_names:
                rows[state_names.index(column)] |= {state_names.index(d) for d in depends if d in state_names}
    return tuple(tuple(sorted(r)) for r in rows)


def _rig_bindings(template: Template) -> dict[str, int]:
    """Each site's rig quantities by the global names its forms use: parameter or state positions."""
    field_names = template.base.params_type.field_names()
    bindings: dict[str, int] = {}
    for site in template.sites:
        for role, param_name in site.params.items():
            bindings[role] = field_names.index(param_name)
        for role, state_name in site.states.items():
            bindings[role] = template.base.state_names.index(state_name)
    return bindings


def _compile(
    template: Template, attachments: Sequence[Attachment], bindings: Mapping[str, Any], tag: str
) -> dict[str, Any]:
    """The template's functions compiled with every site bound to its effects' forms (chained where
    the site takes several) or to its identity; the clock's rate leads the chained site."""
    site_functions: dict[str, Any] = {}
    chain_copies: list[Any] = []
    chained: list[Any] = [_clock_template] if "CLOCK" in bindings else []
    if chained and not any(site.chain for site in template.sites):
        raise CompositionError(
            f"rig {template.base.name}",
            f"rig {template.base.name} has no chained site to integrate the clock its effects read",
        )
    for site in template.sites:
        forms = [a.forms[site.name] for a in attachments if site.name in a.forms]
        if site.chain:
            forms = chained + forms
        site_functions[site.name] = (
            _chained(forms, f"{site.name}__{tag}", bindings, chain_copies) if forms else site.identity
        )
    # every copy sees every site and function by name: a form may call another site (a line's
    # valve-side volume has the port's stiffness), numba resolves them at its first compile
    copies = {
        site_name: copy_function(form, f"{site_name}__{tag}", bindings)
        for site_name, form in site_functions.items()
    }
    for function_name, function in template.functions.items():
        copies[function_name] = copy_function(function, f"{function_name}__{tag}", bindings)
    dispatchers = {name_: njit(cache=False)(copy) for name_, copy in copies.items()}
    # the templates call a site as ``site_<name>`` and a helper by its own name
    callable_names = {
        (f"site_{name_}" if name_ in site_functions else name_): dispatcher
        for name_, dispatcher in dispatchers.items()
    }
    for copy in (*copies.values(), *chain_copies):
        copy.__globals__.update(callable_names)
    return {name_: dispatchers[name_] for name_ in template.functions}


def _initial_guess(
    base: PlantModel, initial: Sequence[tuple[float, int | None]]
) -> Callable[[ModelParams, FloatArray], FloatArray]:
    """The rig's initial guess with the added states after it (``_Layout.initial``)."""
    if not initial:
        return base.initial_guess

    def initial_guess(params: ModelParams, u: FloatArray) -> FloatArray:
        x_base = base.initial_guess(params, u[: len(base.input_names)])
        extra = [x_base[source] if source is not None else value for value, source in initial]
        return np.concatenate([x_base, np.asarray(extra, dtype=np.float64)])

    return initial_guess


def _preparer(
    attachments: Sequence[Attachment], bindings: Mapping[str, int], compiled: Mapping[str, Any]
) -> Callable[[FloatArray, FloatArray], None]:
    """``prepare_state(x, p)``: each attachment's ``prepare`` with its helpers, in order."""
    calls = [
        (a.prepare, tuple(compiled[name] for name in a.helpers)) for a in attachments if a.prepare is not None
    ]

    def prepare_state(x: FloatArray, p: FloatArray) -> None:
        for prepare, helpers in calls:
            prepare(x, p, bindings, *helpers)

    return prepare_state


def _balancer(
    balances: Sequence[Balance], derivative: Any, bindings: Mapping[str, int], scales: Sequence[float]
) -> Callable[[FloatArray, FloatArray, FloatArray], None]:
    """``balance_start(x, u, p)``: each balanced state set to hold its steadied state's rate at zero."""

    def balance_start(x: FloatArray, u: FloatArray, p: FloatArray) -> None:
        dxdt = np.empty(x.size)
        for balance in balances:
            held, steadied = bindings[balance.state], bindings[balance.steadied]
            slides = math.nan if balance.sliding is None else float(balance.sliding(x, p, bindings))
            if math.isfinite(slides):
                x[held] = slides
                continue
            bound = abs(float(balance.limit(x, p, bindings)))
            step = scales[held]
            # the steadied state's rate is affine in a force it carries: one secant step finds the
            # force, the second polishes what the rate's other terms (a damping on its rate) leave
            for _ in range(2):
                derivative(x, u, p, dxdt)
                rate = float(dxdt[steadied])
                x[held] += step
                derivative(x, u, p, dxdt)
                x[held] -= step
                slope = (float(dxdt[steadied]) - rate) / step
                if slope == 0.0 or not math.isfinite(slope) or not math.isfinite(rate):
                    break
                x[held] = min(max(float(x[held]) - rate / slope, -bound), bound)

    return balance_start


def compose(
    template: Template, attachments: Sequence[Attachment] = (), name: str | None = None
) -> ComposedModel:
    """The model of ``template``'s rig with ``attachments`` bound to its sites (module docstring).

    A :class:`CompositionError` (a ``ConfigError`` and a ``ValueError``) names the rig when a form
    attaches at a site the rig lacks or shares one that takes a single effect, or reads a role
    nothing binds."""
    base = template.base
    model_name = name or base.name
    attachments = tuple(attachments)
    _check_sites(template, attachments)
    layout = _layout(base, attachments)
    bindings: dict[str, Any] = {**_rig_bindings(template), **layout.index}
    _check_bindings(base.name, attachments, bindings)
    tag = _signature(model_name, attachments)
    compiled = _compile(template, attachments, bindings, tag)
    params_type = _params_type(base.params_type, layout.params, f"{base.params_type.__name__}_{tag}")
    model = dataclasses.replace(
        base,
        name=model_name,
        params_type=params_type,
        state_names=tuple(layout.state_names),
        state_scales=tuple(layout.scales),
        input_names=tuple(layout.input_names),
        input_defaults=tuple(layout.defaults),
        input_limits=tuple(layout.limits),
        derivative=compiled["derivative"],
        outputs=compiled["outputs"],
        initial_guess=_initial_guess(base, layout.initial),
        steady_free=tuple(layout.steady_free),
        state_lower_bounds=tuple(layout.lower),
        jacobian_rows=_jacobian_rows(base, layout.state_names, attachments),
    )
    balances = [b for a in attachments for b in a.balances]
    return ComposedModel(
        model,
        attachments,
        bindings,
        compiled,
        _preparer(attachments, bindings, compiled),
        _balancer(balances, compiled["derivative"], bindings, layout.scales),
    )


class EffectLibrary:
    """The effects one rig carries, and the models composed from them, each built once.

    ``library()`` is the rig with every effect attached (the gap diagnosis's model, named
    ``<rig>_gap``); ``attach(ids)`` the rig with some of them (a fault script's, named
    ``<rig>+<id>+...``), in the library's order, so that the effects' states keep their order.
    """

    def __init__(self, rig_name: str, template: Template, attachments: Sequence[Attachment]) -> None:
        self.rig_name = rig_name
        self.template = template
        self.attachments = tuple(attachments)
        self._by_id = {a.effect_id: a for a in self.attachments}
        self._built: dict[tuple[str, ...] | None, ComposedModel] = {}

    def library(self) -> ComposedModel:
        """The rig with every effect attached, all at their null values."""
        if None not in self._built:
            self._built[None] = compose(self.template, self.attachments, name=f"{self.rig_name}_gap")
        return self._built[None]

    def attach(self, effect_ids: Sequence[str]) -> ComposedModel:
        """The rig with the named effects attached; a KeyError names the effects it carries."""
        unknown = [e for e in effect_ids if e not in self._by_id]
        if unknown:
            carried = ", ".join(self._by_id)
            raise KeyError(f"the {self.rig_name} rig carries no effect {unknown[0]!r}; it carries {carried}")
        chosen = tuple(a for a in self.attachments if a.effect_id in effect_ids)
        key = tuple(a.effect_id for a in chosen)
        if key not in self._built:
            self._built[key] = compose(self.template, chosen, name="+".join((self.rig_name, *key)))
        return self._built[key]
