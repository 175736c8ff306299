"""CasADi Functions evaluated in place, through numpy arrays bound to their inputs and outputs.

A call through CasADi's Python API converts every argument to a ``DM`` and every result back (a
few microseconds each, tens for a Function of several outputs). A Function called thousands of
times a run with small arguments (a filter's step, a camera's marker poses) is instead bound
once to numpy buffers: :func:`bind` evaluates it on the buffers' contents, and
:class:`BoundFunction` wraps that in a call that copies the arguments in and the results out.
The Function evaluated is the same, so are its results, to the bit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from twosr_mpc.errors import InputError

__all__ = ["bind", "BoundFunction"]


def bind(function: ca.Function, inputs: list[np.ndarray],
         outputs: list[np.ndarray]) -> Callable[[], None]:
    """Bind numpy arrays to a Function's inputs and outputs: a call without arguments then
    evaluates it in place (about 1 us instead of ~10 us through the Python API).

    Parameters
    ----------
    function : casadi.Function
    inputs, outputs : list of numpy.ndarray
        One contiguous float64 array per input and output, of the Function's sizes; the memory
        is read as the Function's matrix column by column (an (n, m) matrix is a C-ordered
        numpy array of shape (m, n), or an F-ordered one of shape (n, m)). They must stay
        alive, and must not be reallocated, while the returned callable is used; an output must
        not share memory with an input.

    Returns
    -------
    callable
        ``evaluate()``: reads the inputs' current contents and writes the outputs.

    Raises
    ------
    InputError
        For arrays of the wrong number, size or type.
    """
    if len(inputs) != function.n_in() or len(outputs) != function.n_out():
        raise InputError(f"{function.name()} takes {function.n_in()} inputs and "
                         f"{function.n_out()} outputs, got {len(inputs)} and {len(outputs)}")
    for i, arr in enumerate(inputs):
        if not function.sparsity_in(i).is_dense():
            raise InputError(f"{function.name()}: input {i} is not dense")
        _check_buffer(arr, function.numel_in(i), f"input {i}")
    for i, arr in enumerate(outputs):
        if not function.sparsity_out(i).is_dense():
            raise InputError(f"{function.name()}: output {i} is not dense")
        _check_buffer(arr, function.numel_out(i), f"output {i}")
    if not hasattr(function, "buffer"):  # pragma: no cover - a CasADi without FunctionBuffer

        def evaluate() -> None:
            args = [ca.DM(function.sparsity_in(i), np.ravel(a, order="K").tolist())
                    for i, a in enumerate(inputs)]
            for out, r in zip(outputs, function.call(args), strict=True):
                np.ravel(out, order="K")[:] = np.asarray(r.nonzeros())

        return evaluate
    buf: Any
    buf, trigger = function.buffer()
    for i, arr in enumerate(inputs):
        buf.set_arg(i, memoryview(arr))   # type: ignore[arg-type]
    for i, arr in enumerate(outputs):
        buf.set_res(i, memoryview(arr))   # type: ignore[arg-type]

    def evaluate_buffer() -> None:
        trigger()
        _ = buf  # keep the buffer alive with the closure

    return evaluate_buffer


def _check_buffer(arr: Any, size: int, what: str) -> None:
    if not isinstance(arr, np.ndarray) or arr.dtype != np.float64 or arr.size != size or not (
            arr.flags.c_contiguous or arr.flags.f_contiguous) or not arr.flags.writeable:
        raise InputError(f"{what} must be a contiguous, writeable float64 numpy array of {size} "
                         f"numbers")

class BoundFunction:
    """A CasADi Function with dense inputs and outputs, called as usual but evaluated in place.

    Parameters
    ----------
    function : casadi.Function
        Every input and output dense.

    Notes
    -----
    ``f(*args)`` takes one array-like per input (a matrix input in CasADi's column-major
    order, or as its (rows, columns) array) and returns a tuple of new numpy arrays: a column
    vector output as shape (n,), a matrix as (rows, columns). Not reentrant: one instance is
    for one thread. A copy (:mod:`copy`, shallow or deep) binds the Function afresh, so an
    object that holds one (a filter) can be copied.

    Raises
    ------
    InputError
        On construction, for a Function with a sparse input or output; on a call, for the
        wrong number of arguments or an argument of the wrong size.
    """

    def __init__(self, function: ca.Function) -> None:
        self.function = function
        self._in = [np.zeros(function.numel_in(i)) for i in range(function.n_in())]
        self._out = [np.zeros(function.numel_out(i)) for i in range(function.n_out())]
        self._shape = [None if function.size2_out(i) == 1
                       else (function.size1_out(i), function.size2_out(i))
                       for i in range(function.n_out())]
        self._evaluate = bind(function, self._in, self._out)

    def __copy__(self) -> BoundFunction:
        return BoundFunction(self.function)

    def __deepcopy__(self, memo: dict[int, Any]) -> BoundFunction:
        # a copy of the buffers would stay unbound (the binding points at the original arrays):
        # bind the Function afresh (it holds no other state)
        return BoundFunction(self.function)

    def __call__(self, *args: Any) -> tuple[np.ndarray, ...]:
        if len(args) != len(self._in):
            raise InputError(f"{self.function.name()} takes {len(self._in)} arguments, "
                             f"got {len(args)}")
        for buf, arg in zip(self._in, args, strict=True):
            a = np.asarray(arg, dtype=float)
            if a.size != buf.size:
                raise InputError(f"{self.function.name()}: an argument of {a.size} numbers "
                                 f"where {buf.size} are expected")
            buf[:] = a.ravel(order="F")
        self._evaluate()
        return tuple(out.copy() if shape is None else out.reshape(shape, order="F").copy()
                     for out, shape in zip(self._out, self._shape, strict=True))
