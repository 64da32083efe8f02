"""The Export tab: pick a format and de-identification, export, download the zip."""

from __future__ import annotations

import tempfile
import threading
from datetime import datetime, timezone
from pathlib import Path

from annotations.errors import TiptrackError


class ExportPanel:
    def __init__(self, session, gui):
        import exporters

        self.session = session
        self.format = gui.add_dropdown("Format", options=list(exporters.FORMATS), initial_value="coco")
        self.deidentify = gui.add_checkbox("De-identify", initial_value=True, hint="no patient-identifying value in any file")
        self.unconfirmed = gui.add_checkbox("Include unconfirmed", initial_value=False,
                                            hint="also frames without a double-confirmed or adjudicated label")
        self.button = gui.add_button("Export", hint="export every case of the workspace and download it as a zip")
        self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
        self.message = gui.add_markdown("")
        self._running = threading.Lock()
        self.button.on_click(lambda _event: self.start())

    def start(self) -> None:
        if not self._running.acquire(blocking=False):
            self.message.content = "An export is already running."
            return
        self.button.disabled = True
        self.progress.visible = True
        self.progress.value = 5.0
        threading.Thread(target=self._run, name="export", daemon=True).start()

    def _run(self) -> None:
        from exporters import ExportOptions, export
        from exporters.archive import zip_folder

        session = self.session
        format_name = self.format.value
        try:
            self.message.content = f"Exporting {format_name}..."
            cases = session.app.workspace.reconciled_cases()
            self.progress.value = 20.0
            stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
            name = f"tiptrack-{format_name}-{stamp}"
            with tempfile.TemporaryDirectory(prefix="tiptrack-export-") as folder:
                options = ExportOptions(deidentify=self.deidentify.value, include_unconfirmed=self.unconfirmed.value)
                result = export(cases, Path(folder) / name, format_name, options)
                self.progress.value = 80.0
                data = zip_folder(result.path)
            self.progress.value = 100.0
            session.client.send_file_download(f"{name}.zip", data, save_immediately=True)
            self.message.content = f"Exported {name}.zip ({len(data) / 1e6:.1f} MB, {len(cases)} case(s))."
        except TiptrackError as exc:
            self.message.content = f"Export failed: {exc}"
        except Exception as exc:  # shown in the browser instead of lost in the server log
            self.message.content = f"Export failed: {type(exc).__name__}: {exc}"
        finally:
            self.button.disabled = False
            self.progress.visible = False
            self._running.release()
