"""The panel's parts, one module each: the fixed top (`top`) and the tabs in the order the page shows
them — `learn`, `reach`, `cameras`, `schedules`, `maps`, `beyond`.

Each tab is a small class built by `app.panel.Panel` as `Tab(panel, gui)` inside its tab of the page:
it adds its controls, registers each through `panel.control` (so a view-only page disables them)
and wires its callbacks through `panel.on_click` / `panel.on_update` (which refuse to act on a
view-only page); a callback calls one `Session` command through `panel.do`, which turns a refused
input into the message line. `show(snapshot)` writes the tab's display elements on each push. What
the panel shares stays in the panel: the message line and its error, the `syncing` flag, and
`_sync_inputs`, which asks a tab to show the session's values again (`show_values`, `show_options`).
"""
