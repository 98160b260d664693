"""ROS parameters of the nodes: one table entry per parameter, with its descriptor.

A :class:`NodeParam` carries what a user sees in ``ros2 param describe``: the type (from
the default), a description with the unit, the read-only flag and the allowed range
(a FloatingPointRange or IntegerRange, from the same :class:`~hover_afsmc.core.params.Range`
that validates the value).  The design dataclasses of the core give their fields' metadata
(:func:`hover_afsmc.core.params.param`), so the controller and reference nodes describe
their parameters from the same source as the offline simulator validates them.
"""

from typing import Any, Callable, Dict, Iterable, Optional, Set

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult

from hover_afsmc.core.config import ConfigError
from hover_afsmc.core.node_params import dataclass_params, NodeParam  # noqa: F401 - API
from hover_afsmc.core.params import from_mapping, ParameterError


class StartupError(Exception):
    """A node cannot start; the message says why (a parameter, a file)."""


def descriptor(p: NodeParam) -> ParameterDescriptor:
    """Build a new ParameterDescriptor of ``p`` (rclpy writes into the one it is given)."""
    text = p.description + (f' [{p.unit}]' if p.unit else '')
    desc = ParameterDescriptor(description=text, read_only=p.read_only)
    if p.choices:
        desc.additional_constraints = 'one of: ' + ', '.join(p.choices)
    rng = p.range
    if rng is not None:
        sample = p.default[0] if isinstance(p.default, (list, tuple)) and p.default \
            else p.default
        if isinstance(sample, int) and not isinstance(sample, bool):
            desc.integer_range = [IntegerRange(from_value=int(rng.low),
                                               to_value=int(rng.high), step=1)]
        else:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(rng.low), to_value=float(rng.high), step=0.0)]
        if rng.low_open:
            extra = f'must be > {rng.low:g}'
            desc.additional_constraints = ', '.join(
                t for t in (desc.additional_constraints, extra) if t)
    return desc


def given_names(node) -> Set[str]:
    """Return the names of the parameters given to ``node`` (parameter files and ``-p``)."""
    return set(getattr(node, '_parameter_overrides', {}))


def declare_params(node, params: Iterable[NodeParam]) -> Dict[str, Any]:
    """Declare every parameter; return their values (overrides applied), validated.

    A type mismatch or a value out of range raises :class:`StartupError` naming the
    parameter.
    """
    # The overrides (parameter files, -p) are checked first, so that a bad value gets this
    # package's one line rather than rclpy's range message.  rclpy keeps them here.
    overrides = getattr(node, '_parameter_overrides', {})
    out = {}
    for p in params:
        override = overrides.get(p.name)
        if override is not None and override.value is not None:
            try:
                p.check(python_value(override.value))
            except ParameterError as exc:
                raise StartupError(f'parameter {exc}') from None
            except TypeError:
                pass                     # a wrong type: rclpy's declaration says so
        try:
            node.declare_parameter(p.name, p.default, descriptor(p))
            value = python_value(node.get_parameter(p.name).value)
            p.check(value)
        except ParameterError as exc:
            raise StartupError(f'parameter {exc}') from None
        except Exception as exc:   # noqa: B902 - rclpy raises several types here
            raise StartupError(f'parameter {p.name!r}: {exc}') from None
        out[p.name] = value
    return out


def python_value(value: Any) -> Any:
    """Return a parameter value as plain Python (lists for the array types)."""
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return list(value)
    return value


def current(node, names: Iterable[str]) -> Dict[str, Any]:
    """Return the current values of the named parameters as plain Python values."""
    return {n: python_value(node.get_parameter(n).value) for n in names}


def build_dataclass(cls, mapping: Dict[str, Any], what: str):
    """``from_mapping`` with the error turned into :class:`StartupError`."""
    try:
        return from_mapping(cls, mapping, what)
    except ParameterError as exc:
        raise StartupError(str(exc)) from None


def validating_callback(node, params: Iterable[NodeParam],
                        check: Optional[Callable[[Dict[str, Any]], None]] = None):
    """Make an on-set callback: every change is checked against its table entry.

    ``check(changes)`` may refuse a combination (raise ParameterError).  A refusal names
    the parameter and the reason, and nothing changes.
    """
    table = {p.name: p for p in params}

    def callback(changed):
        changes = {p.name: python_value(p.value) for p in changed}
        try:
            for name, value in changes.items():
                if name in table:
                    table[name].check(value)
            if check is not None:
                check(changes)
        except (ParameterError, ConfigError, StartupError, ValueError, TypeError) as exc:
            node.get_logger().warning(f'refused parameter change {sorted(changes)}: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)
    return callback


def parameter_to_python(value) -> Any:
    """Convert rcl_interfaces/ParameterValue to a Python value (None if NOT_SET)."""
    kind = value.type
    if kind == 1:
        return value.bool_value
    if kind == 2:
        return int(value.integer_value)
    if kind == 3:
        return float(value.double_value)
    if kind == 4:
        return value.string_value
    arrays = {5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
              8: 'double_array_value', 9: 'string_array_value'}
    if kind in arrays:
        return list(getattr(value, arrays[kind]))
    return None
