"""The arm of a run as a plotly animation whose time slider moves a cursor on the plots.

Each slider step shows the link frames of :mod:`.arm` at one log time (at most
``MAX_FRAMES`` times, evenly spread over the log), the joint target as a grey ghost.
"""

from __future__ import annotations

import numpy as np

from .arm import Arm

MAX_FRAMES = 200

# Moves a vertical cursor on the figures named in CURSOR_TARGETS to the slider's time.
CURSOR_SCRIPT = """<script>(function(){
var arm=document.getElementById('arm');if(!arm)return;
arm.on('plotly_sliderchange',function(e){var t=parseFloat(e.step.value);
CURSOR_TARGETS.forEach(function(id){var d=document.getElementById(id);if(!d)return;
Plotly.relayout(d,{shapes:[{type:'line',xref:'x',yref:'paper',x0:t,x1:t,y0:0,y1:1,
line:{color:'#888',width:1,dash:'dot'}}]});});});})();</script>"""


def arm_figure(arm: Arm, time: np.ndarray):
    """A figure of the arm with one animation frame per slider step."""
    import plotly.graph_objects as go

    indices = np.unique(np.linspace(0, len(time) - 1, MAX_FRAMES).round().astype(int))
    points = arm.frames(arm.q[indices])
    reach = 1.1 * arm.reach
    data = []
    if arm.q_target is not None:
        ghost = arm.frames(arm.q_target)[0]
        data.append(go.Scatter(x=ghost[:, 0], y=ghost[:, 1], mode="lines",
                               line={"color": "#bbb", "width": 4}, name="q_des"))
    data.append(go.Scatter(x=points[0, :, 0], y=points[0, :, 1], mode="lines+markers",
                           line={"color": "#1f77b4", "width": 6}, marker={"size": 9},
                           name=arm.block))
    moving = len(data) - 1
    frames = [go.Frame(name=f"{time[k]:.6g}", traces=[moving],
                       data=[go.Scatter(x=p[:, 0], y=p[:, 1])])
              for k, p in zip(indices, points)]
    steps = [{"method": "animate", "label": f"{time[k]:.2f}", "value": f"{time[k]:.6g}",
              "args": [[f"{time[k]:.6g}"], {"mode": "immediate", "frame": {"duration": 0,
                                                                           "redraw": False},
                                            "transition": {"duration": 0}}]}
             for k in indices]
    play = {"type": "buttons", "x": 0, "y": -0.08, "xanchor": "left", "showactive": False,
            "buttons": [{"label": "play", "method": "animate",
                         "args": [None, {"frame": {"duration": 40, "redraw": False},
                                         "fromcurrent": True, "transition": {"duration": 0}}]}]}
    fig = go.Figure(data=data, frames=frames)
    fig.update_layout(title=f"Arm ({arm.block}, from its logged q)", template="plotly_white",
                      height=520, showlegend=True, updatemenus=[play],
                      sliders=[{"steps": steps, "currentvalue": {"prefix": "t = ",
                                                                 "suffix": " s"},
                                "x": 0.1, "len": 0.9}],
                      xaxis={"range": [-reach, reach], "title": "x (m)"},
                      yaxis={"range": [-reach, reach], "title": "y (m)", "scaleanchor": "x"})
    return fig
