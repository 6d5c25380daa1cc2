"""A scripted (hand-written) team for the Overcooked split-room kitchen, for tests and sanity checks.

Each agent follows the rules of its room: the left cook brings the tomato from the pass counter to the board,
chops it, plates it and passes the plate back; the right cook brings the tomato from the right wall to the pass
counter and delivers the plate. Agents walk along the axis they will face last, so that the last step also
turns them. Works on host-side ``unpack_state`` dicts, one environment at a time.
"""

from medoe.envs.overcooked import (DOWN, HELD, LEFT, ON_PLATE, RIGHT, UP, _DXY, cell, cell_xy, is_floor)

NOOP, INTERACT, TAKE_OFF, CHOP = 0, 5, 6, 7


def _walk(d: int) -> int:
    return d + 1


def _approach(h: dict, i: int, target_cell: int, act: int) -> int:
    """Walk next to ``target_cell`` (a counter) in our room, face it, then ``act``."""
    x, y = cell_xy(h["pos"][i])
    left_room = x < 4
    cx, cy = cell_xy(target_cell)
    stand = face = None
    for d, (dx, dy) in _DXY.items():
        sx, sy = cx - dx, cy - dy
        if is_floor(sx, sy) and (sx < 4) == left_room:
            stand, face = (sx, sy), d
    assert stand is not None, f"{cell_xy(target_cell)} is not reachable from {(x, y)}"
    sx, sy = stand
    if (x, y) != (sx, sy):
        horizontal_last = face in (LEFT, RIGHT)
        if horizontal_last and y != sy or not horizontal_last and x == sx:
            return _walk(DOWN if sy > y else UP)
        return _walk(RIGHT if sx > x else LEFT)
    if h["ori"][i] != face:
        return _walk(face)
    return act


def scripted_action(h: dict, i: int) -> int:
    x, _ = cell_xy(h["pos"][i])
    me = HELD + i
    tomato, plate, chopped = h["tomato"], h["plate"], h["chopped"]
    holds_t, holds_p = tomato == me, plate == me
    empty = not holds_t and not holds_p
    on_counter = lambda code: code < HELD
    middle = lambda code: on_counter(code) and cell_xy(code)[0] == 4
    pass_cell = cell(4, 2)
    if x < 4:                                    # the left cook
        if holds_t and not chopped:
            return _approach(h, i, h["cutboard"], INTERACT)
        if tomato == h["cutboard"] and not chopped:
            return _approach(h, i, h["cutboard"], CHOP)
        if holds_t and chopped and on_counter(plate):
            return _approach(h, i, plate, INTERACT)
        if empty and tomato == h["cutboard"] and chopped:
            return _approach(h, i, h["cutboard"], INTERACT)
        if holds_p and tomato == ON_PLATE:
            return _approach(h, i, pass_cell, INTERACT)
        if empty and tomato == ON_PLATE and on_counter(plate) and not middle(plate):
            return _approach(h, i, plate, INTERACT)
        if empty and middle(tomato) and not chopped:
            return _approach(h, i, tomato, INTERACT)
        return _approach(h, i, pass_cell, NOOP)
    # the right cook
    if holds_p:
        return _approach(h, i, h["deliver"], INTERACT)
    if holds_t:
        return _approach(h, i, pass_cell, INTERACT)
    if empty and tomato == ON_PLATE and middle(plate):
        return _approach(h, i, plate, INTERACT)
    if empty and on_counter(tomato) and cell_xy(tomato)[0] == 8:
        return _approach(h, i, tomato, INTERACT)
    return _approach(h, i, pass_cell, NOOP)
