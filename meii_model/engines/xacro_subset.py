"""The xacro language a build's xacro file may use: what this project's writer emits.

A xacro file is a program: ``$(eval ...)`` runs Python with its builtins, ``$(find ...)``
and ``xacro:include`` read files anywhere, ``${load_yaml(...)}`` too. Before a build's
xacro copy is expanded, :func:`check_subset` reads it as the xacro package will (the same
lexer, xacro's rules for which element is a directive) and accepts only what
:mod:`meii_model.writers.xacro` writes:

- the one namespace declaration ``xmlns:xacro="http://www.ros.org/wiki/xacro"`` on the root,
  and no other anywhere (a rebound or second prefix would hide a directive from a check);
- the directives ``xacro:arg`` (name, default), ``xacro:property`` (name, value),
  ``xacro:if`` / ``xacro:unless`` (value), ``xacro:attribute`` (name, value) and
  ``xacro:macro`` (name, params: plain names), and calls of this file's own macros with
  exactly their parameters;
- in every attribute and text: ``$(arg NAME)`` of a declared argument, and ``${...}``
  expressions of numbers, strings, the file's properties and macro parameters, ``+ - * /``,
  comparisons (``in`` a tuple included), ``and``, ``or``, ``not``, ``a if c else b`` and the
  calls ``float(x)``, ``str(x)`` and ``xacro.fatal(...)``.

Anything else is refused with its line and the construct named: another directive
(``xacro:include``, ``xacro:call``, ``xacro:element``, ...), another substitution
(``$(eval)``, ``$(find)``, ``$(env)``), a Python name (``load_yaml``, ``math``, ``__import__``),
an attribute (``().__class__``), ``**``, a subscript, a lambda, an evaluated comment. What is
left can compute nothing but numbers and short strings; the expansion still runs in a
limited child process (:mod:`.xacro_sandbox`) as a second wall.
"""

from __future__ import annotations

import ast
import re

from lxml import etree

from meii_model.errors import InputError, cut, shown

XACRO_NS = "http://www.ros.org/wiki/xacro"
#: Directive -> (the attributes it must have, those it may have).
DIRECTIVES: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "arg": (frozenset({"name"}), frozenset({"default"})),
    "property": (frozenset({"name", "value"}), frozenset()),
    "if": (frozenset({"value"}), frozenset()),
    "unless": (frozenset({"value"}), frozenset()),
    "attribute": (frozenset({"name", "value"}), frozenset()),
    "macro": (frozenset({"name"}), frozenset({"params"})),
}
#: The functions an expression may call.
CALLS = frozenset({"float", "str"})
#: Names xacro gives a meaning of its own: no property, argument or parameter takes them.
RESERVED = frozenset({"xacro", "python", "math", "True", "False", "None", *CALLS})
#: Bounds on what one expression may hold.
MAX_EXPRESSION = 400  # characters
MAX_STRING = 200  # characters of a string literal
MAX_INTEGER = 10**6  # magnitude of an integer literal
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_ARG = re.compile(r"^arg\s+([A-Za-z][A-Za-z0-9_]*)$")
_OPERATORS = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.USub, ast.UAdd, ast.Not, ast.And,
              ast.Or, ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.Eq, ast.NotEq, ast.In, ast.NotIn)
_NODES = (ast.Expression, ast.Constant, ast.Name, ast.Load, ast.BinOp, ast.UnaryOp,
          ast.BoolOp, ast.Compare, ast.IfExp, ast.Tuple, ast.Call, ast.Attribute)


class _Refused(Exception):
    """A construct outside the subset (its description)."""


def _lexer():
    import xacro

    return xacro.QuickLexer(xacro.LEXER)


def _construct(node: ast.AST, source: str) -> str:
    text = ast.get_source_segment(source, node) or type(node).__name__
    return shown(text, 60)


def _check_expression(expression: str, names: frozenset[str]) -> None:
    if len(expression) > MAX_EXPRESSION:
        raise _Refused(f"an expression of {len(expression)} characters (at most "
                       f"{MAX_EXPRESSION})")  # fmt: skip
    if "$" in expression:
        raise _Refused(f"'$' inside the expression ${{{cut(expression, 60)}}}")
    try:
        tree = ast.parse(expression.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        raise _Refused(f"the expression ${{{cut(expression, 60)}}}, which does not parse (xacro "
                       "ends an expression at its first '}')") from None
    source = expression.strip()
    for node in ast.walk(tree):
        if not isinstance(node, _NODES + _OPERATORS + (ast.boolop, ast.cmpop, ast.operator,
                                                       ast.unaryop)):  # fmt: skip
            raise _Refused(f"{type(node).__name__.lower()} {_construct(node, source)}")
        if isinstance(node, ast.operator | ast.unaryop | ast.cmpop) and not isinstance(
                node, _OPERATORS):  # fmt: skip
            raise _Refused(f"the operator {type(node).__name__} in {shown(source, 60)}")
        _check_node(node, source, names)


def _check_node(node: ast.AST, source: str, names: frozenset[str]) -> None:
    if isinstance(node, ast.Constant):
        value = node.value
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise _Refused(f"the constant {_construct(node, source)}")
        if isinstance(value, str) and len(value) > MAX_STRING:
            raise _Refused(f"a string of {len(value)} characters (at most {MAX_STRING})")
        if isinstance(value, int) and abs(value) > MAX_INTEGER:
            raise _Refused(f"the integer {_construct(node, source)} (at most {MAX_INTEGER:g})")
    elif isinstance(node, ast.Attribute):
        if not (isinstance(node.value, ast.Name) and node.value.id == "xacro"
                and node.attr == "fatal"):  # fmt: skip
            raise _Refused(f"the attribute {_construct(node, source)}")
    elif isinstance(node, ast.Call):
        fatal = isinstance(node.func, ast.Attribute)
        plain = isinstance(node.func, ast.Name) and node.func.id in CALLS
        if node.keywords or not (fatal or plain) or (plain and len(node.args) != 1) or any(
                isinstance(a, ast.Starred) for a in node.args):  # fmt: skip
            raise _Refused(f"the call {_construct(node, source)}")
    elif isinstance(node, ast.Name) and node.id not in {*names, *CALLS, "xacro"}:
        raise _Refused(f"the name {node.id!r}, which is none of the file's properties or "
                       "parameters")  # fmt: skip


def _check_text(text: str, names: frozenset[str], args: frozenset[str]) -> None:
    """Every ``$`` construct of an attribute or a text, as xacro's lexer splits it."""
    if "$" not in text:
        return
    lexer = _lexer()
    try:
        lexer.lex(text)
    except Exception:  # noqa: BLE001 - xacro's own "invalid expression"
        raise _Refused(f"the text {shown(text, 60)}, which xacro cannot read") from None
    while lexer.peek():
        kind, token = lexer.next()
        if kind == lexer.EXPR:
            _check_expression(token[2:-1], names)
        elif kind == lexer.EXTENSION:
            match = _ARG.match(token[2:-1].strip())
            if match is None:
                word = token[2:-1].split(None, 1)[0] if token[2:-1].split() else ""
                raise _Refused(f"the substitution $({word} ...) in {shown(token, 60)}; only "
                               "$(arg NAME) is allowed")  # fmt: skip
            if match.group(1) not in args:
                raise _Refused(f"$(arg {match.group(1)}) of an undeclared argument")
        elif kind == lexer.DOLLAR_DOLLAR_BRACE:
            raise _Refused(f"the escape {shown(token, 60)}")


def _local(element) -> str | None:
    """The directive name of an element in the xacro namespace, else None."""
    if not isinstance(element.tag, str):
        return None
    qname = etree.QName(element)
    return qname.localname if qname.namespace == XACRO_NS else None


def _declared(root) -> tuple[frozenset[str], frozenset[str], dict[str, frozenset[str]]]:
    """(names an expression may use, declared arguments, macro -> its parameters)."""
    names, args, macros = set(), set(), {}
    for element in root.iter():
        directive = _local(element)
        name = element.get("name", "")
        if directive in ("property", "arg", "macro") and (
                not _NAME.match(name) or name in RESERVED):  # fmt: skip
            raise _Refused(f"the {directive} name {shown(name, 40)} (a plain name that xacro "
                           "does not reserve)")  # fmt: skip
        if directive == "property":
            names.add(name)
        elif directive == "arg":
            args.add(name)
        elif directive == "macro":
            params = element.get("params", "").split()
            bad = [p for p in params if not _NAME.match(p) or p in RESERVED]
            if bad:
                raise _Refused(f"the macro parameter {shown(bad[0], 40)} (plain names only: "
                               "no blocks, defaults or forwarding)")  # fmt: skip
            if element.getparent() is not root:
                raise _Refused("a macro defined inside another element")
            macros[name] = frozenset(params)
            names.update(params)
    return frozenset(names), frozenset(args), macros


def _check_namespaces(root) -> None:
    for element in root.iter():
        if not isinstance(element.tag, str):
            continue
        parent = element.getparent()
        inherited = parent.nsmap if parent is not None else {}
        declared = {k: v for k, v in element.nsmap.items() if inherited.get(k) != v}
        allowed = {"xacro": XACRO_NS} if element is root else {}
        if any(allowed.get(prefix) != uri for prefix, uri in declared.items()):
            raise _Refused(f"the namespace declarations {shown(declared, 60)} (only "
                           f'xmlns:xacro="{XACRO_NS}" on the root)')  # fmt: skip
        for key in element.attrib:
            if etree.QName(key).namespace is not None:
                raise _Refused(f"the namespaced attribute {shown(key, 60)}")


def _check_element(element, names, args, macros) -> None:
    directive = _local(element)
    if directive is not None:
        if directive in DIRECTIVES:
            required, optional = DIRECTIVES[directive]
            keys = set(element.attrib)
            if not required <= keys or keys - required - optional:
                raise _Refused(f"xacro:{directive} with the attributes "
                               f"{', '.join(sorted(keys)) or 'none'} (it takes "
                               f"{', '.join(sorted(required | optional))})")  # fmt: skip
            if directive in ("property", "arg", "attribute") and len(element):
                raise _Refused(f"xacro:{directive} with content (a block)")
        elif directive in macros:
            if set(element.attrib) != macros[directive] or len(element):
                raise _Refused(f"the call xacro:{directive} with attributes "
                               f"{', '.join(sorted(element.attrib)) or 'none'} (its parameters: "
                               f"{', '.join(sorted(macros[directive]))})")  # fmt: skip
        else:
            raise _Refused(f"the directive xacro:{directive}")
    for value in element.attrib.values():
        _check_text(value, names, args)
    for text in (element.text, element.tail):
        if text:
            _check_text(text, names, args)


def check_subset(root: etree._Element, name: str) -> None:
    """Refuse (InputError: the file, the line, the construct) a xacro tree that uses anything
    but the subset of the module docstring."""
    line = getattr(root, "sourceline", None)
    try:
        _check_namespaces(root)
        names, args, macros = _declared(root)
        line = None
        for element in root.iter():
            line = element.sourceline
            if isinstance(element, etree._Comment):
                if "xacro:eval-comments" in (element.text or ""):
                    raise _Refused("a comment that turns on xacro:eval-comments")
                if element.tail:
                    _check_text(element.tail, names, args)
                continue
            if isinstance(element, etree._ProcessingInstruction | etree._Entity):
                raise _Refused(f"the {type(element).__name__.strip('_').lower()} "
                               f"{shown(str(element), 40)}")  # fmt: skip
            _check_element(element, names, args, macros)
        for sibling in (*root.itersiblings(preceding=True), *root.itersiblings()):
            if not isinstance(sibling, etree._Comment):
                raise _Refused(f"{shown(str(sibling), 40)} beside the root element")
    except _Refused as exc:
        where = f", line {line}" if line else ""
        raise InputError(f"xacro {name}{where}: not allowed in a build's xacro: {exc} (only "
                         "properties, arguments, arithmetic on them and the file's own macros; "
                         "validate evaluates nothing else)") from None  # fmt: skip


__all__ = ["CALLS", "DIRECTIVES", "MAX_EXPRESSION", "check_subset"]
