import importlib.util
import pathlib

_spec = importlib.util.spec_from_file_location(
    "_leafwind_noise_stub", pathlib.Path(__file__).with_name("_noise_stub.py")
)
_stub = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_stub)
_stub.install()
