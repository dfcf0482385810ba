"""The control panel room: one class per folder or panel, each built from a
:class:`app.ui.context.PanelContext`.
Rule: panels import the context, never :class:`app.ui.gui.LabGui`.
"""
