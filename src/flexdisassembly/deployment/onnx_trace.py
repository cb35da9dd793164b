"""numpy's array functions over ONNX nodes: the feature formulas traced into a graph.

The agents' observation features (:mod:`flexdisassembly.observation.features`) are pure
functions of an array module ``xp`` (numpy for evaluation, jax.numpy inside the jitted
rollout). :class:`OnnxNumpy` is a third such module: called with it, the same functions
record ``onnx.helper`` nodes instead of computing, so an exported graph runs the
features' own formulas, never a hand-made copy of them. Only the subset of numpy the
features and the actor use is here (a missing one is an ``AttributeError`` at export,
never a silent difference), with numpy's dtype promotion and broadcasting; the batch
axis, the first, is the one dynamic dimension (``None`` in a shape).

One function has no ONNX operator of the same precision: ``arctan2``. ONNX has no Atan2,
and onnxruntime's Atan has no float64 kernel; it is built from the float32 Atan with the
quadrant fix-up, refined by one Newton step in float64 (error below 1e-15 rad); ``arcsin``
is built on it. ``linalg.solve`` (``line_fit``'s 181 small fits per step) is unrolled
elimination over static-size systems (:class:`_Linalg`).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

_N = 1_000_003  # stands for the batch axis while numpy works out a broadcast shape


def _broadcast(*shapes: tuple) -> tuple:
    out = np.broadcast_shapes(*(tuple(_N if d is None else d for d in s) for s in shapes))
    return tuple(None if d == _N else d for d in out)


class Graph:
    """The nodes and constants of one graph being traced."""

    def __init__(self) -> None:
        from onnx import helper, numpy_helper

        self.helper, self.numpy_helper = helper, numpy_helper
        self.nodes: list[Any] = []
        self.initializers: list[Any] = []
        self.inputs: list[Any] = []
        self.batch: str | None = None  # int64 [1]: the batch size, from the first input
        self._count = 0

    def fresh(self, stem: str) -> str:
        self._count += 1
        return f"{stem}_{self._count}"

    def node(self, op: str, inputs: Sequence[str], **attrs: Any) -> str:
        out = self.fresh(op.lower())
        self.nodes.append(self.helper.make_node(op, list(inputs), [out], **attrs))
        return out

    def const(self, value: Any, dtype: Any = None) -> Sym:
        array = np.asarray(value, dtype=dtype)
        name = self.fresh("c")
        self.initializers.append(self.numpy_helper.from_array(array, name))
        return Sym(self, name, array.shape, array.dtype)

    def ints(self, values: Sequence[int]) -> str:
        return self.const(np.asarray(values, np.int64)).name

    def input(self, name: str, dtype: Any, shape: tuple, doc: str = "") -> Sym:
        """A graph input (``None`` in ``shape``: the batch axis, named ``N``)."""
        dtype = np.dtype(dtype)
        info = self.helper.make_tensor_value_info(name, self.helper.np_dtype_to_tensor_dtype(dtype),
                                                  ["N" if d is None else d for d in shape])
        info.doc_string = doc
        self.inputs.append(info)
        sym = Sym(self, name, tuple(shape), dtype)
        if self.batch is None and shape and shape[0] is None:
            self.batch = self.node("Slice", [self.node("Shape", [name]), self.ints([0]), self.ints([1])])
        return sym

    def output(self, sym: Sym, name: str, doc: str = "") -> Any:
        """``sym`` as the graph output ``name`` (an Identity node names it)."""
        self.nodes.append(self.helper.make_node("Identity", [sym.name], [name]))
        info = self.helper.make_tensor_value_info(name, self.helper.np_dtype_to_tensor_dtype(sym.dtype),
                                                  ["N" if d is None else d for d in sym.shape])
        info.doc_string = doc
        return info


class Sym:
    """A traced array: a tensor of the graph with a static shape (batch axis ``None``) and a numpy dtype."""

    __array_priority__ = 1000  # numpy scalars and arrays on the left defer to Sym's operators

    def __init__(self, graph: Graph, name: str, shape: tuple, dtype: Any):
        self.g, self.name, self.shape, self.dtype = graph, name, tuple(shape), np.dtype(dtype)

    @property
    def ndim(self) -> int:
        return len(self.shape)

    def __bool__(self) -> bool:
        raise TypeError("a traced array has no truth value (the formula branches on data: use xp.where)")

    def _new(self, op: str, inputs: Sequence[str], shape: tuple, dtype: Any, **attrs: Any) -> Sym:
        return Sym(self.g, self.g.node(op, inputs, **attrs), shape, dtype)

    def astype(self, dtype: Any) -> Sym:
        dtype = np.dtype(dtype)
        if dtype == self.dtype:
            return self
        return self._new("Cast", [self.name], self.shape, dtype, to=self.g.helper.np_dtype_to_tensor_dtype(dtype))

    def reshape(self, *shape: Any) -> Sym:
        shape = tuple(shape[0]) if len(shape) == 1 and isinstance(shape[0], (tuple, list)) else tuple(shape)
        if sum(d is None for d in shape) > 1:
            raise ValueError(f"reshape: at most one batch axis, got {shape}")
        target = self.g.ints([-1 if d is None else d for d in shape])
        return self._new("Reshape", [self.name, target], shape, self.dtype)

    def unary(self, op: str) -> Sym:
        return self._new(op, [self.name], self.shape, self.dtype)

    def __neg__(self) -> Sym:
        return self.unary("Neg")

    def __getitem__(self, key: Any) -> Sym:
        if isinstance(key, Sym):  # integer-array indexing of the first axis
            return self._new("Gather", [self.name, key.name], key.shape + self.shape[1:], self.dtype, axis=0)
        return _basic_index(self, key if isinstance(key, tuple) else (key,))

    # arithmetic and comparisons, with numpy's promotion and broadcasting
    def __add__(self, o): return binary("Add", self, o)
    def __radd__(self, o): return binary("Add", o, self)
    def __sub__(self, o): return binary("Sub", self, o)
    def __rsub__(self, o): return binary("Sub", o, self)
    def __mul__(self, o): return binary("Mul", self, o)
    def __rmul__(self, o): return binary("Mul", o, self)
    def __truediv__(self, o): return binary("Div", self, o)
    def __rtruediv__(self, o): return binary("Div", o, self)
    def __matmul__(self, o): return binary("MatMul", self, o)
    def __lt__(self, o): return binary("Less", self, o, boolean=True)
    def __le__(self, o): return binary("LessOrEqual", self, o, boolean=True)
    def __gt__(self, o): return binary("Greater", self, o, boolean=True)
    def __ge__(self, o): return binary("GreaterOrEqual", self, o, boolean=True)
    def __and__(self, o): return binary("And", self, o, boolean=True)
    def __or__(self, o): return binary("Or", self, o, boolean=True)
    def __rand__(self, o): return binary("And", o, self, boolean=True)
    def __ror__(self, o): return binary("Or", o, self, boolean=True)
    def __eq__(self, o): return binary("Equal", self, o, boolean=True)  # type: ignore[override]
    def __ne__(self, o): return ~binary("Equal", self, o, boolean=True)  # type: ignore[override]
    __hash__ = object.__hash__  # a Sym stays usable as a key though == is traced

    def __invert__(self) -> Sym:
        if self.dtype != np.dtype(bool):
            raise NotImplementedError(f"~: only a boolean array is traced, got {self.dtype}")
        return self.unary("Not")

    def __mod__(self, o: Any) -> Sym:
        """numpy's ``%`` (the sign of the divisor): ONNX's ``Mod(fmod=1)`` has the dividend's; fixed up."""
        a, b = promote(self, lift(self.g, o, self))
        if not np.issubdtype(a.dtype, np.floating):
            return binary("Mod", a, b)
        r = Sym(self.g, self.g.node("Mod", [a.name, b.name], fmod=1), _broadcast(a.shape, b.shape), a.dtype)
        wrong = (r != 0) & ((r < 0) != (b < 0))
        return Sym(self.g, self.g.node("Where", [wrong.name, (r + b).name, r.name]), r.shape, r.dtype)

    def transpose(self, perm: Sequence[int]) -> Sym:
        perm = [_axis(p, self.ndim) for p in perm]
        return self._new("Transpose", [self.name], tuple(self.shape[p] for p in perm), self.dtype, perm=perm)

    def __pow__(self, power: Any) -> Sym:
        if power != 2:
            raise NotImplementedError(f"power: only ** 2 is traced, got ** {power!r}")
        return self * self


def lift(graph: Graph, value: Any, like: Any = None) -> Sym:
    """``value`` as a traced array: a Python scalar takes ``like``'s dtype as numpy would (weak scalars)."""
    if isinstance(value, Sym):
        return value
    if isinstance(value, (bool, int, float)) and not isinstance(value, np.generic) and isinstance(like, Sym):
        return graph.const(value, np.result_type(like.dtype, value))
    return graph.const(value)


def promote(*syms: Sym) -> list[Sym]:
    """``syms`` cast to their common numpy dtype."""
    dtype = np.result_type(*(s.dtype for s in syms))
    return [s.astype(dtype) for s in syms]


def binary(op: str, a: Any, b: Any, boolean: bool = False) -> Sym:
    graph = a.g if isinstance(a, Sym) else b.g
    a, b = lift(graph, a, b), lift(graph, b, a)
    if op in ("And", "Or"):
        a, b = a.astype(bool), b.astype(bool)
    else:
        a, b = promote(a, b)
    if op == "MatMul":
        shape = a.shape[:-1] + b.shape[-1:]
    else:
        shape = _broadcast(a.shape, b.shape)
    return Sym(graph, graph.node(op, [a.name, b.name]), shape, np.dtype(bool) if boolean else a.dtype)


def _basic_index(x: Sym, key: tuple) -> Sym:
    """``x[key]`` for ints, slices of step 1, ``None`` and one ``...``: Slice, Squeeze, Unsqueeze."""
    real = sum(k is not None and k is not Ellipsis for k in key)
    if key.count(Ellipsis) > 1 or real > x.ndim:
        raise IndexError(f"index {key!r} does not fit a {x.ndim}-d array")
    at = key.index(Ellipsis) if Ellipsis in key else len(key)
    key = key[:at] + (slice(None),) * (x.ndim - real) + key[at + 1:]
    starts, ends, axes, squeeze, unsqueeze, shape = [], [], [], [], [], []
    axis = 0
    for k in key:
        if k is None:
            unsqueeze.append(len(shape))
            shape.append(1)
            continue
        dim = x.shape[axis]
        if k != slice(None):
            if dim is None:
                raise IndexError("the batch axis can only be taken whole (:) or through ...")
            if isinstance(k, slice):
                lo, hi, step = k.indices(dim)
                if step != 1:
                    raise IndexError(f"slice step {step}: only step 1 is traced")
                starts.append(lo), ends.append(max(hi, lo)), axes.append(axis)
                shape.append(max(hi - lo, 0))
            else:
                i = int(k) % dim if -dim <= int(k) < dim else None
                if i is None:
                    raise IndexError(f"index {k} is out of range for an axis of {dim}")
                starts.append(i), ends.append(i + 1), axes.append(axis), squeeze.append(axis)
        else:
            shape.append(dim)
        axis += 1
    g, name = x.g, x.name
    if axes:
        name = g.node("Slice", [name, g.ints(starts), g.ints(ends), g.ints(axes)])
    if squeeze:
        name = g.node("Squeeze", [name, g.ints(squeeze)])
    if unsqueeze:
        name = g.node("Unsqueeze", [name, g.ints(unsqueeze)])
    return Sym(g, name, tuple(shape), x.dtype)


def _axis(axis: int, ndim: int) -> int:
    if not -ndim <= axis < ndim:
        raise ValueError(f"axis {axis} is out of range for {ndim} dimensions")
    return axis % ndim


class OnnxNumpy:
    """The ``xp`` that traces: the numpy functions the features and the actor call."""

    float32, float64, int32, int64 = np.float32, np.float64, np.int32, np.int64
    inf, pi = np.inf, np.pi

    def __init__(self, graph: Graph):
        self.g = graph

    def asarray(self, value: Any, dtype: Any = None) -> Sym:
        if isinstance(value, Sym):
            return value if dtype is None else value.astype(dtype)
        return self.g.const(value, dtype)

    # elementwise
    def cos(self, x): return x.unary("Cos")
    def sin(self, x): return x.unary("Sin")
    def sqrt(self, x): return x.unary("Sqrt")
    def log(self, x): return x.unary("Log")
    def abs(self, x): return x.unary("Abs")
    def sign(self, x): return x.unary("Sign")
    def tanh(self, x): return x.unary("Tanh")
    def maximum(self, a, b): return binary("Max", a, b)
    def minimum(self, a, b): return binary("Min", a, b)

    def clip(self, x: Sym, lo: Any, hi: Any) -> Sym:
        lo_c, hi_c = lift(self.g, lo, x), lift(self.g, hi, x)
        if lo_c.shape or hi_c.shape:
            return self.minimum(self.maximum(x, lo_c), hi_c)
        x, lo_c, hi_c = promote(x, lo_c, hi_c)
        return x._new("Clip", [x.name, lo_c.name, hi_c.name], x.shape, x.dtype)

    def where(self, cond: Sym, a: Any, b: Any) -> Sym:
        if not isinstance(a, Sym) and not isinstance(b, Sym):
            dtype = np.result_type(a, b)
            a, b = self.g.const(a, dtype), self.g.const(b, dtype)
        a, b = lift(self.g, a, b), lift(self.g, b, a)
        a, b = promote(a, b)
        shape = _broadcast(cond.shape, a.shape, b.shape)
        return cond._new("Where", [cond.astype(bool).name, a.name, b.name], shape, a.dtype)

    def arctan2(self, y: Sym, x: Sym) -> Sym:
        """atan2 in float64 (module docstring): float32 Atan with the quadrant fix-up, one Newton step."""
        y, x = promote(y, x)
        rough = self.asarray(y / x, np.float32).unary("Atan").astype(y.dtype)  # NaN where x == 0: not selected
        pi = np.pi
        axis_value = self.where(y > 0, pi / 2, self.where(y < 0, -pi / 2, 0.0))
        rough = self.where(x > 0, rough, self.where(x < 0, self.where(y >= 0, rough + pi, rough - pi), axis_value))
        c, s = self.cos(rough), self.sin(rough)
        # y cos t - x sin t = r sin(theta - t) and x cos t + y sin t = r cos(theta - t): one Newton step on theta
        step = (y * c - x * s) / (x * c + y * s)
        return self.where(self.abs(x) + self.abs(y) > 0, rough + step, 0.0)

    # shapes
    def stack(self, xs: Sequence[Any], axis: int = 0) -> Sym:
        xs = promote(*(lift(self.g, x) for x in xs))
        shape = _broadcast(*(x.shape for x in xs))
        if any(x.shape != shape for x in xs):
            raise ValueError(f"stack: shapes differ, {[x.shape for x in xs]}")
        axis = _axis(axis, len(shape) + 1)
        parts = [self.g.node("Unsqueeze", [x.name, self.g.ints([axis])]) for x in xs]
        out = shape[:axis] + (len(xs),) + shape[axis:]
        return Sym(self.g, self.g.node("Concat", parts, axis=axis), out, xs[0].dtype)

    def concatenate(self, xs: Sequence[Any], axis: int = 0) -> Sym:
        xs = promote(*(lift(self.g, x) for x in xs))
        axis = _axis(axis, xs[0].ndim)
        sizes = [x.shape[axis] for x in xs]
        shape = list(xs[0].shape)
        shape[axis] = None if None in sizes else sum(sizes)
        return Sym(self.g, self.g.node("Concat", [x.name for x in xs], axis=axis), tuple(shape), xs[0].dtype)

    def repeat(self, x: Sym, repeats: int, axis: int) -> Sym:
        axis = _axis(axis, x.ndim)
        if x.shape[axis] != 1:
            raise NotImplementedError("repeat: only an axis of length 1 is traced (it is a Tile)")
        reps = [1] * x.ndim
        reps[axis] = int(repeats)
        shape = x.shape[:axis] + (int(repeats),) + x.shape[axis + 1:]
        return x._new("Tile", [x.name, self.g.ints(reps)], shape, x.dtype)

    def _filled(self, shape_name: str, shape: tuple, dtype: Any, fill: float = 0.0) -> Sym:
        value = self.g.numpy_helper.from_array(np.full(1, fill, dtype=dtype))
        return Sym(self.g, self.g.node("ConstantOfShape", [shape_name], value=value), shape, dtype)

    def zeros(self, shape: Any, dtype: Any = np.float64) -> Sym:
        shape = tuple(shape) if isinstance(shape, (tuple, list)) else (shape,)
        if None not in shape:
            return self.g.const(np.zeros(shape, dtype))
        if shape.index(None) != 0 or shape.count(None) > 1 or self.g.batch is None:
            raise ValueError(f"zeros: only the first axis may be the batch axis, got {shape}")
        name = self.g.node("Concat", [self.g.batch, self.g.ints(shape[1:])], axis=0) if len(shape) > 1 else self.g.batch
        return self._filled(name, shape, dtype)

    def zeros_like(self, x: Sym) -> Sym:
        return self._filled(self.g.node("Shape", [x.name]), x.shape, x.dtype)

    def ones_like(self, x: Sym) -> Sym:
        return self._filled(self.g.node("Shape", [x.name]), x.shape, x.dtype, 1.0)

    def arcsin(self, x: Sym) -> Sym:
        """asin in float64 (onnxruntime's Asin has no float64 kernel): ``arctan2(x, sqrt((1 - x)(1 + x)))``."""
        return self.arctan2(x, self.sqrt(self.maximum((1.0 - x) * (1.0 + x), 0.0)))

    def take_along_axis(self, a: Sym, indices: Sym, axis: int) -> Sym:
        """``GatherElements``: only where ``indices`` has ``a``'s rank and, off ``axis``, its shape (no broadcast)."""
        axis = _axis(axis, a.ndim)
        if indices.ndim != a.ndim or any(i != j for k, (i, j) in enumerate(zip(indices.shape, a.shape)) if k != axis):
            raise NotImplementedError(f"take_along_axis: indices {indices.shape} must match {a.shape} off axis {axis}")
        return a._new("GatherElements", [a.name, indices.astype(np.int64).name], indices.shape, a.dtype, axis=axis)

    def einsum(self, subscripts: str, *operands: Sym) -> Sym:
        """``einsum`` for terms that all start with ``...`` (broadcast batch axes): each operand's letters
        transposed and unsqueezed onto one common order, multiplied, the letters not in the output summed."""
        terms, _, out = subscripts.replace(" ", "").partition("->")
        terms = terms.split(",")
        if not _ or len(terms) != len(operands) or not all(t.startswith("...") for t in terms + [out]):
            raise NotImplementedError(f"einsum: only explicit '...'-led terms are traced, got {subscripts!r}")
        terms, out = [t[3:] for t in terms], out[3:]
        letters = list(dict.fromkeys("".join(terms)))
        if set(out) - set(letters) or len(set(out)) != len(out):
            raise ValueError(f"einsum: bad output {out!r} for {subscripts!r}")
        m, prod = len(letters), None
        for term, x in zip(terms, promote(*(lift(self.g, o) for o in operands))):
            lead = x.ndim - len(term)
            if lead < 0 or len(set(term)) != len(term):
                raise NotImplementedError(f"einsum: term {term!r} does not fit a {x.ndim}-d operand")
            order = [c for c in letters if c in term]
            if order != list(term):
                x = x.transpose(list(range(lead)) + [lead + term.index(c) for c in order])
            missing = [j - m for j, c in enumerate(letters) if c not in term]
            if missing:
                shape = list(x.shape)
                for ax in reversed(missing):  # from the last axis back: each negative axis is the output's
                    shape.insert(len(shape) + 1 + ax, 1)
                x = x._new("Unsqueeze", [x.name, self.g.ints(missing)], tuple(shape), x.dtype)
            prod = x if prod is None else prod * x
        kept = list(letters)
        for j, c in enumerate(letters):  # the first first: the later letters keep their negative axes
            if c not in out:
                prod = self.sum(prod, axis=j - m)
                kept.remove(c)
        if kept != list(out):
            lead = prod.ndim - len(kept)
            prod = prod.transpose(list(range(lead)) + [lead + kept.index(c) for c in out])
        return prod

    @property
    def linalg(self) -> _Linalg:
        return _Linalg(self)

    # reductions
    def _reduce(self, op: str, x: Sym, axis: int, keepdims: bool, as_input: bool = False) -> Sym:
        axis = _axis(axis, x.ndim)
        shape = x.shape[:axis] + ((1,) if keepdims else ()) + x.shape[axis + 1:]
        if as_input:  # ReduceSum takes its axes as an input from opset 13, the others from opset 18
            return x._new(op, [x.name, self.g.ints([axis])], shape, x.dtype, keepdims=int(keepdims))
        return x._new(op, [x.name], shape, x.dtype, axes=[axis], keepdims=int(keepdims))

    def sum(self, x, axis=-1, keepdims=False): return self._reduce("ReduceSum", x, axis, keepdims, as_input=True)
    def min(self, x, axis=-1, keepdims=False): return self._reduce("ReduceMin", x, axis, keepdims)
    def max(self, x, axis=-1, keepdims=False): return self._reduce("ReduceMax", x, axis, keepdims)
    def mean(self, x, axis=-1, keepdims=False): return self._reduce("ReduceMean", x, axis, keepdims)

    def argmin(self, x: Sym, axis: int = -1) -> Sym:
        axis = _axis(axis, x.ndim)  # the first minimum, as numpy (select_last_index=0)
        return x._new("ArgMin", [x.name], x.shape[:axis] + x.shape[axis + 1:], np.int64, axis=axis, keepdims=0)


class _Linalg:
    """``xp.linalg`` of the tracer: ``solve`` only."""

    def __init__(self, xp: OnnxNumpy):
        self.xp = xp

    def solve(self, a: Sym, b: Sym) -> Sym:
        """``numpy.linalg.solve`` for a batch of small systems ``a (..., n, n)``, ``b (..., n, k)``, ``n``
        static: Gaussian elimination without pivoting, unrolled into ``O(n^3)`` elementwise nodes.

        Why no pivoting: the systems traced (line_fit's ridge-regularised normal equations) are
        symmetric positive definite, where elimination without pivoting is backward stable (it is
        ``LDL^T``) and needs no data-dependent row swap, so the graph is a fixed elementwise chain over
        the whole batch; no square roots either (Cholesky's), so no float64 kernel is missing. On a
        matrix that needs pivoting (a zero or tiny leading minor) it is inaccurate, not refused."""
        n = a.shape[-1]
        if a.ndim < 2 or a.shape[-2] != n or n is None or b.ndim != a.ndim or b.shape[-2] != n:
            raise NotImplementedError(f"linalg.solve: a (..., n, n) and b (..., n, k) of static n, got "
                                      f"{a.shape} and {b.shape}")
        a, b = promote(a, b)
        m = [[a[..., i, j:j + 1] for j in range(n)] for i in range(n)]  # (..., 1): broadcast over b's k
        r = [b[..., i, :] for i in range(n)]
        for p in range(n):
            for i in range(p + 1, n):
                f = m[i][p] / m[p][p]
                for j in range(p + 1, n):
                    m[i][j] = m[i][j] - f * m[p][j]
                r[i] = r[i] - f * r[p]
        x: list[Any] = [None] * n
        for i in reversed(range(n)):
            acc = r[i]
            for j in range(i + 1, n):
                acc = acc - m[i][j] * x[j]
            x[i] = acc / m[i][i]
        return self.xp.stack(x, axis=-2)
