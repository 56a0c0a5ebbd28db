# SPDX-License-Identifier: GPL-3.0-or-later
"""``bumpkit farm``: render batches and bakes as Open Job Description job bundles.

A job bundle is a folder with ``template.yaml`` (the job, ``jobtemplate-2023-09``) and what the
job reads (copies of the scenes or height images). Every task runs Bumpkit's own command line
(``python -m bumpkit render …``, ``bake-normals …``, ``farm patchmap-part …``) on a worker, so a
farm that runs OpenJD (e.g. AWS Deadline Cloud) renders and bakes exactly as this machine does.

No ``bpy`` here: writing a bundle needs ``openjd-model`` (validation) and PyYAML; running one
on this machine (``--run-local``) needs ``openjd-cli``. Neither is bundled with the extension.
"""
