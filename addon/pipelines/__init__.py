# SPDX-License-Identifier: GPL-3.0-or-later
"""The bakes: checked, atomic pipelines that the command line and the sidebar operators both call."""
