"""How the scripts here treat their paths and their faults, one way for all of them:

- an input is checked to be a regular file before it is opened: a FIFO would block the open,
  and a folder is not "no such file";
- an output file is written to a hidden temporary file in its own folder and renamed into place
  when whole, so that a full disk, a file-size limit or an interrupt leaves no half-written file;
- an output folder keeps a manifest of the files its script wrote there, and a file that the
  manifest does not list is never replaced;
- an error is one line on stderr and an exit status: 2 for an argument, an input or an output
  path that cannot be used, 1 for a failure while working (a full disk), 130 when interrupted;
  never a traceback.

Standard library only: perf_gate.py and ncu_summary.py run without numpy.
"""

import argparse
import errno
import importlib
import os
import signal
import stat
import sys

USAGE = 2
FAILURE = 1
INTERRUPTED = 130

# The errors of a write that say the path cannot be used (the user's to change), not that the
# machine failed while writing.
USAGE_ERRNOS = {errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOENT, errno.ENOTDIR, errno.EISDIR,
                errno.ENAMETOOLONG, errno.ELOOP, errno.EEXIST}


class ScriptError(Exception):
    """A refusal or a failure: str() is its one line, status the exit status."""

    def __init__(self, message, status=USAGE):
        super().__init__(message)
        self.status = status


def require(prog, *modules):
    """Imports the modules a script needs from Debian's packages; where this interpreter lacks
    one (the python3 first on PATH may), one line and exit 2."""
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError as e:
            print(f"{prog}: error: {e}: run it with /usr/bin/python3 (Debian's python3-numpy, python3-h5py, "
                  "python3-matplotlib)", file=sys.stderr)
            sys.exit(USAGE)


class ArgumentParser(argparse.ArgumentParser):
    """argparse whose errors are one line (a ScriptError, exit 2) instead of usage and message."""

    def error(self, message):
        raise ScriptError(f"{message} (see --help)")


def reason(e):
    return e.strerror or str(e)


def attr_text(v):
    """An HDF5 string attribute as str (h5py gives bytes or str, by how it was written)."""
    return v.decode() if isinstance(v, bytes) else str(v)


def kind_of(mode):
    for test, name in ((stat.S_ISREG, "a regular file"), (stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISLNK, "a symbolic link")):
        if test(mode):
            return name
    return "not a file"


def check_type(path, what, is_type, wanted, missing):
    """Refuses (ScriptError) unless path (or what a link names) passes is_type (stat.S_ISREG,
    stat.S_ISDIR), before anything opens it: "<what> <path>: a FIFO, not <wanted>"."""
    label = f"{what} {path}" if what else path
    try:
        st = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        raise ScriptError(f"{label}: {missing}")
    except OSError as e:
        raise ScriptError(f"{label}: cannot read: {reason(e)}")
    if not is_type(st.st_mode):
        raise ScriptError(f"{label}: {kind_of(st.st_mode)}, not {wanted}")


def check_input(path, what=""):
    """Refuses unless path is a regular file; `what` names the option ("--notes") in the message."""
    check_type(path, what, stat.S_ISREG, "a regular file", "no such file")


def check_folder(path, what=""):
    """Refuses unless path is a folder."""
    check_type(path, what, stat.S_ISDIR, "a folder", "no such folder")


def read_text(path, what=""):
    """The UTF-8 text of a checked input file."""
    check_input(path, what)
    label = f"{what} {path}" if what else path
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except UnicodeDecodeError as e:
        raise ScriptError(f"{label}: not UTF-8 text (byte {e.start})")
    except OSError as e:
        raise ScriptError(f"{label}: cannot read: {reason(e)}")


def write_error(path, e):
    return ScriptError(f"{path}: cannot write: {reason(e)}", USAGE if e.errno in USAGE_ERRNOS else FAILURE)


def temporary_beside(path):
    """A hidden name in path's folder for the file that becomes path; it keeps path's extension
    (matplotlib picks the format by it)."""
    folder, base = os.path.split(path)
    stem, ext = os.path.splitext(base)
    return os.path.join(folder, f".{stem}.partial-{os.getpid()}{ext}")


def remove_quietly(path):
    try:
        os.remove(path)
    except OSError:
        pass


def write_whole(path, write, replace=False):
    """Writes the file `path` whole or not at all: write(tmp) writes a temporary file beside it,
    which is renamed over path when whole. An existing path is replaced only with replace=True,
    and only a regular file."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise write_error(path, e)
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise ScriptError(f"{path}: {kind_of(st.st_mode)}, not a regular file; not replaced")
    if st is not None and not replace:
        raise ScriptError(f"{path} exists; not replaced")
    tmp = temporary_beside(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    except OSError as e:
        remove_quietly(tmp)
        raise write_error(path, e)
    except BaseException:
        remove_quietly(tmp)
        raise


def write_text(path, text, replace=False):
    def write(tmp):
        with open(tmp, "x", encoding="utf-8") as f:
            f.write(text)
    write_whole(path, write, replace)


def write_stdout(text):
    """Writes text to standard output; a full disk or a closed pipe there is a ScriptError (1)."""
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except OSError as e:
        raise stdout_error(e)


def stdout_error(e):
    try:  # what is still buffered cannot be written either: drop it rather than fail again at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass
    return ScriptError(f"cannot write to standard output: {reason(e)}", FAILURE)


class OutputFolder:
    """An output folder whose files are written whole or not at all, and that never loses a file
    its script did not write.

    write(rel, fn) has fn write the file to a hidden temporary file beside its place; nothing is
    in place before commit(), which renames them all into place, removes what the manifest of
    the previous run listed and this one did not write (never an input), and writes the new
    manifest. A file already in place is replaced only where the folder's manifest lists it.
    On any error (use it as a context manager) the temporary files and every folder this run
    created are removed, and the folder is as it was."""

    def __init__(self, path, manifest, owner, what="--out", inputs=()):
        self.path = path
        self.manifest = os.path.join(path, manifest)
        self.owner = owner
        self.what = what
        self.inputs = {os.path.realpath(p) for p in inputs}
        self.names = []  # the files of this run, in the order written: the new manifest
        self.temps = {}  # rel -> temporary file
        self.created = []  # folders this run made, parents first
        if not path:
            raise ScriptError(f"{what}: the path is empty")
        try:
            st = os.stat(path)
        except (FileNotFoundError, NotADirectoryError):
            st = None
        except OSError as e:
            raise ScriptError(f"{what} {path}: cannot use it: {reason(e)}")
        if st is not None and not stat.S_ISDIR(st.st_mode):
            raise ScriptError(f"{what} {path}: {kind_of(st.st_mode)}, not a folder")
        if st is None:
            self.make_folders(path, f"{what} {path}")
        self.previous = self.read_manifest()

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        if kind is not None:
            self.abort()
        return False

    def make_folders(self, path, label):
        missing = []
        p = os.path.abspath(path)
        while not os.path.lexists(p):
            missing.append(p)
            parent = os.path.dirname(p)
            if parent == p:
                break
            p = parent
        for folder in reversed(missing):
            try:
                os.mkdir(folder)
            except OSError as e:
                self.abort()
                named = "" if folder == os.path.abspath(path) else f" {folder}"
                raise ScriptError(f"{label}: cannot create the folder{named}: {reason(e)}",
                                  USAGE if e.errno in USAGE_ERRNOS else FAILURE)
            self.created.append(folder)

    def read_manifest(self):
        try:
            st = os.lstat(self.manifest)
        except FileNotFoundError:
            return []
        except OSError as e:
            raise ScriptError(f"{self.manifest}: cannot read: {reason(e)}")
        if not stat.S_ISREG(st.st_mode):
            raise ScriptError(f"{self.manifest}: {kind_of(st.st_mode)}, not {self.owner}'s list of the files it wrote")
        try:
            with open(self.manifest, encoding="utf-8") as f:
                lines = [line.strip() for line in f]
        except (OSError, UnicodeDecodeError) as e:
            raise ScriptError(f"{self.manifest}: cannot read {self.owner}'s list of the files it wrote: "
                              f"{reason(e) if isinstance(e, OSError) else 'not UTF-8 text'}")
        return [rel for rel in lines if rel and not os.path.isabs(rel) and ".." not in rel.split("/")]

    def target(self, rel):
        return os.path.join(self.path, rel)

    def check_target(self, rel):
        """Refuses to replace what this script did not write."""
        target = self.target(rel)
        try:
            st = os.lstat(target)
        except FileNotFoundError:
            return
        except OSError as e:
            raise write_error(target, e)
        if not stat.S_ISREG(st.st_mode):
            raise ScriptError(f"{target}: {kind_of(st.st_mode)}, not a file {self.owner} wrote; not replaced")
        if rel not in self.previous:
            raise ScriptError(f"{target} exists and {self.owner} did not write it (not in {self.manifest}); "
                              f"not replaced: move it away or choose another {self.what}")

    def write(self, rel, write):
        """Has write(tmp) write the file that becomes DIR/rel; True if it wrote one (a plot with
        nothing to draw writes none)."""
        target = self.target(rel)
        folder = os.path.dirname(target)
        if not os.path.isdir(folder):
            if os.path.lexists(folder):
                raise ScriptError(f"{folder}: {kind_of(os.lstat(folder).st_mode)}, not a folder; not replaced")
            self.make_folders(folder, folder)
        tmp = temporary_beside(target)
        self.temps[rel] = tmp
        try:
            write(tmp)
        except OSError as e:
            raise write_error(target, e)
        if not os.path.exists(tmp):
            del self.temps[rel]
            return False
        self.check_target(rel)
        self.names.append(rel)
        return True

    def keep(self, rel):
        """DIR/rel stays as it is and stays listed, if an earlier run listed it."""
        if rel in self.previous and rel not in self.names:
            self.names.append(rel)

    def write_manifest_temp(self, names):
        tmp = temporary_beside(self.manifest) + f".{len(self.temps)}"
        self.temps[f"manifest {len(self.temps)}"] = tmp
        try:
            with open(tmp, "x", encoding="utf-8") as f:
                f.write("\n".join(names) + "\n")
        except OSError as e:
            raise write_error(self.manifest, e)
        return tmp

    def commit(self):
        """Puts every file in place; only renames and removals, so that a full disk cannot stop it
        half-way. Until the new manifest is in place the folder's manifest lists every file in it
        that this script wrote, the previous run's and this one's."""
        final = self.write_manifest_temp(self.names)
        union = self.names + [rel for rel in self.previous if rel not in self.names]
        widened = self.write_manifest_temp(union) if set(self.names) - set(self.previous) else None
        try:
            if widened:
                os.replace(widened, self.manifest)
            for rel in self.names:
                if rel in self.temps:
                    os.replace(self.temps.pop(rel), self.target(rel))
            for rel in self.previous:
                p = self.target(rel)
                if rel not in self.names and os.path.isfile(p) and not os.path.islink(p) and \
                        os.path.realpath(p) not in self.inputs:
                    os.remove(p)
            os.replace(final, self.manifest)
        except OSError as e:
            raise ScriptError(f"{self.path}: cannot put the files in place: {reason(e)}", FAILURE)
        self.temps = {}
        self.created = []

    def abort(self):
        for tmp in self.temps.values():
            remove_quietly(tmp)
        self.temps = {}
        for folder in reversed(self.created):
            try:
                os.rmdir(folder)
            except OSError:
                pass
        self.created = []


# What a write to a full disk, past a file-size limit, to a closed pipe or to a failing device raises.
WRITE_FAULTS = {errno.ENOSPC, errno.EFBIG, errno.EPIPE, errno.EIO, errno.EDQUOT}


def say_unexpected(prog, e):
    text = str(e).strip().splitlines()
    print(f"{prog}: error: unexpected {type(e).__name__}" + (f": {text[0]}" if text else ""), file=sys.stderr)


def interrupt(signum, frame):
    raise KeyboardInterrupt


def run(prog, main, *args, failure=FAILURE):
    """Runs a script's body, main(*args), and returns its exit status. A ScriptError is one line
    and its status; Ctrl-C or SIGTERM one line and 130; a failed write to standard output one
    line and 1; anything unexpected one line and 1: never a traceback. `failure` replaces 1 for
    a script whose 1 means something else (perf_gate.py: a regression). SIGXFSZ is ignored, so
    that a file-size limit (ulimit -f) is an error of the write, not a kill."""
    old = {s: signal.getsignal(s) for s in (signal.SIGXFSZ, signal.SIGTERM)}
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, interrupt)
    try:
        status = main(*args)
        try:
            sys.stdout.flush()
        except OSError as e:
            raise stdout_error(e)
    except ScriptError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        status = failure if e.status == FAILURE else e.status
    except OSError as e:
        # Every file a script writes goes through write_whole or OutputFolder, which name it: a
        # write fault that reaches here is a print() to standard output.
        if e.errno in WRITE_FAULTS:
            print(f"{prog}: error: {stdout_error(e)}", file=sys.stderr)
        else:
            say_unexpected(prog, e)
        status = failure
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; no output was left half-written", file=sys.stderr)
        status = INTERRUPTED
    except Exception as e:  # the last safety net: the cases above have their own messages
        say_unexpected(prog, e)
        status = failure
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    return status
