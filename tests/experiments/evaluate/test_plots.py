from expertnav.experiments.evaluate import pick_examples


def test_pick_examples_includes_failures():
    eps = [{"end": "goal", "l2": float(i)} for i in range(12)] + [{"end": "collision", "l2": 1.0},
                                                                 {"end": "timeout", "l2": 2.0}]
    idx = pick_examples(eps, 9)
    assert len(idx) == 9 and len(set(idx)) == 9 and {12, 13} <= set(idx)
    assert pick_examples(eps[:2], 9) == [0, 1]


def test_fig4_legend_names_every_colour_it_draws():
    """Each end's path colour has its own legend line (timeouts were orange under 'failed', red), and the
    placed obstacles have their own colour and entry (they were orange squares, like the timeout marker)."""
    import numpy as np
    from matplotlib.colors import to_rgba

    from expertnav.experiments.evaluate.plots import END_STYLE, _draw_episode, legend_handles
    from expertnav.core.plotting import LAYOUT_COLOR, draw_layout, new_figure
    from expertnav.method.demos.schema import layout_obstacles

    handles = legend_handles(placed=True)
    lines = {h.get_label(): to_rgba(h.get_color()) for h in handles if hasattr(h, "get_linestyle")
             and h.get_linestyle() == "-"}
    path = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    drawn = {}
    for end in END_STYLE:
        _, ax = new_figure()
        _draw_episode(ax, path, end, None, [0.0, 0.0, 0.0], [1.0, 1.0])
        drawn[end] = to_rgba(ax.lines[0].get_color())  # the policy's path
        assert list(lines.values()).count(drawn[end]) == 1, end
        assert end in next(label for label, c in lines.items() if c == drawn[end])
    assert len(set(drawn.values())) == 3
    _, ax = new_figure()
    draw_layout(ax, layout_obstacles([{"type": "box", "center": [1.0, 1.0], "size": [0.5, 0.5], "yaw": 0.0, "height": 0.5}]))
    placed = next(h for h in handles if h.get_label() == "placed obstacle")
    assert to_rgba(ax.patches[0].get_facecolor()) == to_rgba(placed.get_facecolor()) == to_rgba(LAYOUT_COLOR)
    markers = [to_rgba(h.get_color()) for h in handles if hasattr(h, "get_color")]
    assert to_rgba(LAYOUT_COLOR) not in markers + list(drawn.values())
    assert "placed obstacle" not in [h.get_label() for h in legend_handles()]
