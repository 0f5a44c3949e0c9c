"""The two numba decorators every kernel module compiles with.

:data:`jit` compiles a kernel (a function called from Python);
:data:`inline` compiles a helper that numba inlines into each kernel calling
it. Both cache the compiled code on disk (``cache=True``) and release the
GIL (``nogil=True``), so :func:`ftp.kernels.threads.run_rows` may split a
batch over threads.
"""

from __future__ import annotations

import numba as nb

__all__ = ["jit", "inline"]

#: A kernel: compiled once, cached on disk, the GIL released.
jit = nb.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
#: Helpers of the kernels, inlined into them: half the time of a call (arrays passed
#: as arguments cost more than the arithmetic here), but compiled again at every call
#: site. So each kernel calls each inlined helper from one place, and the large helpers
#: that a task may not need (a pose's and a tool axis's rows, the smallest eigenvalue) are
#: :data:`jit` functions instead: called, compiled once for every kernel.
inline = nb.njit(cache=True, nogil=True, fastmath=False, error_model="numpy", inline="always")
